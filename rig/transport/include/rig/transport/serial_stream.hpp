#pragma once
// A serial link on the io_context: boost::asio::serial_port for real USB/UART ports and
// pseudo-terminals alike (libserialport cannot open ptys; docs/architecture.md §2). Raw 8N1 at the
// given baud, input flushed on open (stale bytes from before we came are not ours).
// The ByteStream contract (byte_stream.hpp): I/O thread only; open() returns its errors;
// read/write failures go to on_error once, and the stream closes itself (Disconnected).
// Tracing: with a logger name ("stand", "kit"), every chunk read and written is logged in hex at
// trace level on that logger (rigd --log-level kit=trace); nothing is formatted otherwise.

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/serial_port.hpp>

#include "rig/core/result.hpp"
#include "rig/log/log.hpp"
#include "rig/transport/byte_stream.hpp"

namespace rig::transport {

class SerialStream final : public ByteStream {
 public:
  explicit SerialStream(boost::asio::io_context& io, const std::string& trace_logger = "");
  ~SerialStream() override;

  Status open(const std::string& path, unsigned baud) override;
  void start(OnData on_data, OnError on_error) override;
  void write(std::string bytes) override;
  void close() override;
  bool is_open() const override { return port_ && port_->is_open(); }
  const std::string& path() const { return path_; }

 private:
  void read_loop();
  void pump();
  void fail(const std::string& what, const boost::system::error_code& ec);

  boost::asio::io_context& io_;
  std::unique_ptr<boost::asio::serial_port> port_;
  std::string path_;
  OnData on_data_;
  OnError on_error_;
  std::deque<std::string> out_;
  bool writing_ = false;
  uint64_t gen_ = 0;  // bumped on close: completions of a closed port's operations are ignored
  std::array<char, 4096> buf_{};
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
  std::shared_ptr<spdlog::logger> trace_;  // null: no tracing
};

}  // namespace rig::transport
