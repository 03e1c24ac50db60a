#include "control_socket.hpp"

#include <cstdio>
#include <memory>

#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>

namespace rig::app {
namespace asio = boost::asio;
using local = asio::local::stream_protocol;

namespace {
struct Conn : std::enable_shared_from_this<Conn> {
  Conn(local::socket s, ControlSocket::Handler& h) : sock(std::move(s)), handler(h) {}
  void next() {
    asio::async_read_until(sock, buf, '\n', [self = shared_from_this()](boost::system::error_code ec, std::size_t n) {
      if (ec) return;
      const std::string line(asio::buffers_begin(self->buf.data()),
                             asio::buffers_begin(self->buf.data()) + static_cast<std::ptrdiff_t>(n));
      self->buf.consume(n);
      nlohmann::json reply;
      const auto req = nlohmann::json::parse(line, nullptr, false);
      if (req.is_discarded() || !req.is_object() || !req.contains("cmd") || !req["cmd"].is_string()) {
        reply = {{"ok", false}, {"error", "request must be a JSON object with a string field 'cmd'"}};
      } else {
        try {
          reply = self->handler(req);
          reply["ok"] = true;
        } catch (const std::exception& e) {
          reply = {{"ok", false}, {"error", e.what()}};
        }
      }
      auto out = std::make_shared<std::string>(reply.dump() + "\n");
      asio::async_write(self->sock, asio::buffer(*out), [self, out](boost::system::error_code e, std::size_t) {
        if (!e) self->next();
      });
    });
  }
  local::socket sock;
  asio::streambuf buf;
  ControlSocket::Handler& handler;
};
}  // namespace

ControlSocket::ControlSocket(asio::io_context& io, std::string path, Handler h)
    : path_(std::move(path)), acceptor_(io), handler_(std::move(h)) {
  std::remove(path_.c_str());
  acceptor_.open();
  acceptor_.bind(local::endpoint(path_));
  acceptor_.listen();
  accept();
}

ControlSocket::~ControlSocket() {
  boost::system::error_code ec;
  acceptor_.close(ec);
  std::remove(path_.c_str());
}

void ControlSocket::accept() {
  acceptor_.async_accept([this](boost::system::error_code ec, local::socket s) {
    if (ec) return;
    std::make_shared<Conn>(std::move(s), handler_)->next();
    accept();
  });
}

}  // namespace rig::app
