#pragma once
// rigd's control socket until the REST API lands: JSON lines on a Unix-domain socket, one reply
// per request ({"ok":true,…} or {"ok":false,"error":"…"}). `rigctl` speaks it. Requests are
// handled on the I/O thread, so an e-stop acts within one loop turn. Threading: I/O thread.

#include <functional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/local/stream_protocol.hpp>
#include <nlohmann/json.hpp>

namespace rig::app {

class ControlSocket {
 public:
  using Handler = std::function<nlohmann::json(const nlohmann::json&)>;  ///< throws for an error reply
  ControlSocket(boost::asio::io_context& io, std::string path, Handler h);
  ~ControlSocket();

 private:
  void accept();
  std::string path_;
  boost::asio::local::stream_protocol::acceptor acceptor_;
  Handler handler_;
};

}  // namespace rig::app
