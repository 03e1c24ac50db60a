#pragma once
// A simulated serial device: the master side of a pseudo-terminal, served on the io_context.
// The slave is set raw and one slave descriptor stays open inside the simulator, so the master
// never sees EIO between clients (docs/architecture.md §2). A stable symlink (like /dev/serial/by-id)
// points at the current slave, so a reopened link keeps its name.
//
// Output can be paced at a baud rate (10 bits per byte, 8N1), as a real UART would deliver it,
// and is written in small chunks so lines split across reads exactly as on hardware.
// Threading: I/O thread only. Errors: construction throws std::system_error; I/O errors are
// logged and end the read loop (the device decides whether to reopen).

#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/posix/stream_descriptor.hpp>
#include <boost/asio/steady_timer.hpp>

namespace rig::sim {

class PtyEndpoint {
 public:
  using OnBytes = std::function<void(std::string_view)>;

  /// link: path of the symlink to create (replaced if present).
  PtyEndpoint(boost::asio::io_context& io, std::string link, double baud = 0);
  ~PtyEndpoint();

  void start(OnBytes on_bytes);
  /// Queues bytes for the host. Returns false (and queues nothing) when the queue would exceed
  /// `max_queue` bytes: the caller counts an overrun, as a kit with a full UART buffer would.
  /// Queues bytes; false (nothing queued) when the modelled UART backlog would exceed max_queue.
  bool write(std::string bytes, std::size_t max_queue = SIZE_MAX);
  /// The modelled UART backlog [bytes]: queued bytes less what the line would have sent already.
  std::size_t backlog() const;
  std::size_t queued() const { return queued_; }

  /// Fault injection: stop reading and writing (bytes pile up unread) / resume.
  void set_stalled(bool s);
  bool stalled() const { return stalled_; }
  /// Fault injection: close the pseudo-terminal (the host sees a hang-up), then open a new one
  /// behind the same symlink after `reopen_after_s` (< 0: never).
  void drop(double reopen_after_s);
  /// Opens a new pseudo-terminal behind the symlink now (after drop); no-op when open.
  void reopen();
  bool is_open() const { return master_ != nullptr; }

  const std::string& link() const { return link_; }
  const std::string& slave_path() const { return slave_; }
  double baud() const { return baud_; }

 private:
  void open();
  void close();
  void read_loop();
  void pump();

  boost::asio::io_context& io_;
  std::string link_, slave_;
  double baud_;
  std::unique_ptr<boost::asio::posix::stream_descriptor> master_;
  int slave_fd_ = -1;
  OnBytes on_bytes_;
  std::deque<std::string> out_;
  std::deque<std::chrono::steady_clock::time_point> queued_at_;  ///< when each out_ entry was written
  std::size_t queued_ = 0;
  bool writing_ = false, stalled_ = false;
  uint64_t gen_ = 0;  ///< bumped on close: completions of a dropped pty's writes must not touch the new one
  boost::asio::steady_timer pace_timer_, reopen_timer_;
  std::chrono::steady_clock::time_point line_free_;  // when the paced line is idle again
  std::array<char, 4096> rbuf_{};
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::sim
