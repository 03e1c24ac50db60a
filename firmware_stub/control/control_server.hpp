#pragma once
// The simulator's control channel: JSON lines on a Unix-domain socket. Tests and rigd's
// simulated operator use it to change the world (surface, height, air, thrust), read ground
// truth and inject faults. Every accepted command is appended to a ground-truth log (JSON lines)
// with the simulation time. One reply line per request: {"ok":true,...} or
// {"ok":false,"error":"<reason naming the field>"}. Threading: I/O thread.

#include <fstream>
#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/local/stream_protocol.hpp>
#include <nlohmann/json.hpp>

namespace rig::sim {

class ControlServer {
 public:
  /// handler: request → reply object (throw std::exception for an error reply).
  using Handler = std::function<nlohmann::json(const nlohmann::json&)>;
  ControlServer(boost::asio::io_context& io, std::string socket_path, std::string truth_log, Handler h,
                std::function<double()> now);
  ~ControlServer();
  const std::string& path() const { return path_; }
  /// Appends `entry` to the ground-truth log with the simulation time (an event, not a command).
  void log(nlohmann::json entry);

 private:
  void accept();
  struct Session;
  boost::asio::io_context& io_;
  std::string path_;
  boost::asio::local::stream_protocol::acceptor acceptor_;
  std::ofstream log_;
  Handler handler_;
  std::function<double()> now_;
};

}  // namespace rig::sim
