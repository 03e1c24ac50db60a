#include "rig/transport/serial_stream.hpp"

#include <termios.h>

#include <boost/asio/write.hpp>

namespace rig::transport {
namespace asio = boost::asio;

SerialStream::SerialStream(asio::io_context& io, const std::string& trace_logger) : io_(io) {
  if (!trace_logger.empty()) trace_ = log::get(trace_logger);
}

SerialStream::~SerialStream() {
  *alive_ = false;
  close();
}

Status SerialStream::open(const std::string& path, unsigned baud) {
  close();
  path_ = path;
  port_ = std::make_unique<asio::serial_port>(io_);
  boost::system::error_code ec;
  port_->open(path, ec);
  if (ec) return Error{Errc::kDisconnected, "cannot open " + path + ": " + ec.message()};
  using sp = asio::serial_port_base;
  port_->set_option(sp::baud_rate(baud), ec);
  if (ec) return Error{Errc::kPermanent, path + ": baud rate " + std::to_string(baud) + " refused: " + ec.message()};
  port_->set_option(sp::character_size(8), ec);
  port_->set_option(sp::parity(sp::parity::none), ec);
  port_->set_option(sp::stop_bits(sp::stop_bits::one), ec);
  port_->set_option(sp::flow_control(sp::flow_control::none), ec);
  ::tcflush(port_->native_handle(), TCIFLUSH);
  return ok_status();
}

void SerialStream::start(OnData on_data, OnError on_error) {
  on_data_ = std::move(on_data);
  on_error_ = std::move(on_error);
  read_loop();
}

void SerialStream::read_loop() {
  if (!is_open()) return;
  port_->async_read_some(asio::buffer(buf_),
                         [this, alive = alive_, gen = gen_](boost::system::error_code ec, std::size_t n) {
                           if (!*alive || gen != gen_) return;  // the port was closed (or reopened) meanwhile
                           if (ec) return fail("read", ec);
                           if (trace_) log::trace_bytes(*trace_, "rx", std::string_view(buf_.data(), n));
                           if (on_data_) on_data_(std::string_view(buf_.data(), n));
                           if (!*alive || gen != gen_) return;  // the reader closed or destroyed us
                           read_loop();
                         });
}

void SerialStream::write(std::string bytes) {
  if (!is_open()) return;
  if (trace_) log::trace_bytes(*trace_, "tx", bytes);
  out_.push_back(std::move(bytes));
  pump();
}

void SerialStream::pump() {
  if (writing_ || out_.empty() || !is_open()) return;
  writing_ = true;
  asio::async_write(*port_, asio::buffer(out_.front()),
                    [this, alive = alive_, gen = gen_](boost::system::error_code ec, std::size_t) {
                      // A write to a port since closed must not touch the new port's queue.
                      if (!*alive || gen != gen_) return;
                      writing_ = false;
                      if (ec) return fail("write", ec);
                      out_.pop_front();
                      pump();
                    });
}

void SerialStream::fail(const std::string& what, const boost::system::error_code& ec) {
  if (ec == asio::error::operation_aborted || !is_open()) return;
  close();
  if (on_error_) on_error_(Error{Errc::kDisconnected, path_ + ": " + what + " failed: " + ec.message()});
}

void SerialStream::close() {
  if (port_) {
    boost::system::error_code ec;
    port_->close(ec);
  }
  out_.clear();
  writing_ = false;
  ++gen_;
}

}  // namespace rig::transport
