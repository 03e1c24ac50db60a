#include "control_server.hpp"

#include <cstdio>

#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

namespace rig::sim {
namespace asio = boost::asio;
using local = asio::local::stream_protocol;

struct ControlServer::Session : std::enable_shared_from_this<Session> {
  Session(ControlServer& s, local::socket sock) : server(s), socket(std::move(sock)) {}
  void read() {
    asio::async_read_until(socket, buf, '\n', [self = shared_from_this()](boost::system::error_code ec, std::size_t n) {
      if (ec) return;
      std::string line(asio::buffers_begin(self->buf.data()),
                       asio::buffers_begin(self->buf.data()) + static_cast<std::ptrdiff_t>(n));
      self->buf.consume(n);
      self->handle(line);
    });
  }
  void handle(const std::string& line) {
    nlohmann::json reply;
    try {
      const auto req = nlohmann::json::parse(line);
      if (!req.is_object() || !req.contains("cmd") || !req["cmd"].is_string()) {
        throw std::runtime_error("request must be a JSON object with a string field 'cmd'");
      }
      reply = server.handler_(req);
      reply["ok"] = true;
      if (req["cmd"] != "truth" && req["cmd"] != "ping" && req["cmd"] != "status") server.log(req);
    } catch (const nlohmann::json::parse_error& e) {
      reply = {{"ok", false}, {"error", std::string("not JSON: ") + e.what()}};
    } catch (const std::exception& e) {
      reply = {{"ok", false}, {"error", e.what()}};
    }
    auto out = std::make_shared<std::string>(reply.dump() + "\n");
    asio::async_write(socket, asio::buffer(*out),
                      [self = shared_from_this(), out](boost::system::error_code ec, std::size_t) {
                        if (!ec) self->read();
                      });
  }
  ControlServer& server;
  local::socket socket;
  asio::streambuf buf;
};

ControlServer::ControlServer(asio::io_context& io, std::string path, std::string truth_log, Handler h,
                             std::function<double()> now)
    : io_(io),
      path_(std::move(path)),
      acceptor_(io),
      log_(truth_log, std::ios::app),
      handler_(std::move(h)),
      now_(std::move(now)) {
  std::remove(path_.c_str());
  acceptor_.open();
  acceptor_.bind(local::endpoint(path_));
  acceptor_.listen();
  accept();
}

ControlServer::~ControlServer() {
  boost::system::error_code ec;
  acceptor_.close(ec);
  std::remove(path_.c_str());
}

void ControlServer::log(nlohmann::json entry) {
  entry["t_sim"] = now_();
  log_ << entry.dump() << "\n";
  log_.flush();
}

void ControlServer::accept() {
  acceptor_.async_accept([this](boost::system::error_code ec, local::socket s) {
    if (ec) return;
    std::make_shared<Session>(*this, std::move(s))->read();
    accept();
  });
}

}  // namespace rig::sim
