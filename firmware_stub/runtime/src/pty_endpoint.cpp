#include "sim/runtime/pty_endpoint.hpp"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <system_error>

#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>

namespace rig::sim {
namespace asio = boost::asio;

PtyEndpoint::PtyEndpoint(asio::io_context& io, std::string link, double baud)
    : io_(io), link_(std::move(link)), baud_(baud), pace_timer_(io), reopen_timer_(io) {
  open();
}

PtyEndpoint::~PtyEndpoint() {
  *alive_ = false;
  close();
  std::error_code ec;
  std::filesystem::remove(link_, ec);
}

void PtyEndpoint::open() {
  const int m = ::posix_openpt(O_RDWR | O_NOCTTY);
  if (m < 0) throw std::system_error(errno, std::generic_category(), "posix_openpt");
  char name[128];
  if (::grantpt(m) != 0 || ::unlockpt(m) != 0 || ::ptsname_r(m, name, sizeof name) != 0) {
    const int e = errno;
    ::close(m);
    throw std::system_error(e, std::generic_category(), "pseudo-terminal set-up");
  }
  slave_ = name;
  slave_fd_ = ::open(name, O_RDWR | O_NOCTTY);
  if (slave_fd_ < 0) throw std::system_error(errno, std::generic_category(), "open " + slave_);
  termios t{};
  ::tcgetattr(slave_fd_, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(slave_fd_, TCSANOW, &t);
  master_ = std::make_unique<asio::posix::stream_descriptor>(io_, m);
  std::error_code ec;
  std::filesystem::remove(link_, ec);
  std::filesystem::create_symlink(slave_, link_);
  line_free_ = std::chrono::steady_clock::now();
}

void PtyEndpoint::close() {
  if (master_) {
    boost::system::error_code ec;
    master_->close(ec);
    master_.reset();
  }
  if (slave_fd_ >= 0) {
    ::close(slave_fd_);
    slave_fd_ = -1;
  }
  pace_timer_.cancel();
  writing_ = false;
  ++gen_;
}

void PtyEndpoint::start(OnBytes on_bytes) {
  on_bytes_ = std::move(on_bytes);
  read_loop();
}

void PtyEndpoint::read_loop() {
  if (!master_ || stalled_) return;
  master_->async_read_some(asio::buffer(rbuf_), [this, alive = alive_](boost::system::error_code ec, std::size_t n) {
    if (!*alive) return;
    if (ec) return;  // closed (drop) or no client: the device decides; a reopen restarts the loop
    if (!stalled_ && on_bytes_) on_bytes_(std::string_view(rbuf_.data(), n));
    read_loop();
  });
}

// What a real UART would still hold: the queued bytes less those its line would have sent by
// now had this process not been starved of CPU (the writer catches up; see pump()).
std::size_t PtyEndpoint::backlog() const {
  if (baud_ <= 0 || queued_ == 0) return queued_;
  const double behind_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - line_free_).count();
  if (behind_s <= 0) return queued_;
  const auto credit = static_cast<std::size_t>(behind_s * baud_ / 10.0);
  return credit >= queued_ ? 0 : queued_ - credit;
}

bool PtyEndpoint::write(std::string bytes, std::size_t max_queue) {
  if (bytes.empty()) return true;
  if (max_queue != SIZE_MAX && backlog() + bytes.size() > max_queue) return false;
  queued_ += bytes.size();
  out_.push_back(std::move(bytes));
  queued_at_.push_back(std::chrono::steady_clock::now());
  pump();
  return true;
}

void PtyEndpoint::pump() {
  if (writing_ || stalled_ || !master_ || out_.empty()) return;
  // At most ~1 ms of line time per write when paced; whole buffers otherwise.
  const auto now = std::chrono::steady_clock::now();
  std::size_t chunk = out_.front().size();
  if (baud_ > 0) {
    if (line_free_ > now) {
      writing_ = true;
      pace_timer_.expires_at(line_free_);
      pace_timer_.async_wait([this, alive = alive_, gen = gen_](boost::system::error_code ec) {
        if (!*alive || ec || gen != gen_) return;
        writing_ = false;
        pump();
      });
      return;
    }
    const double bytes_per_s = baud_ / 10.0;
    chunk = std::min(chunk, std::max<std::size_t>(1, static_cast<std::size_t>(bytes_per_s * 1e-3)));
    // The line is busy from when the bytes were there, not from when this (possibly starved)
    // process got round to writing them: a late writer catches up instead of losing line time,
    // so the modelled UART drains at its baud rate in real time.
    line_free_ = std::max(line_free_, queued_at_.front()) +
                 std::chrono::nanoseconds(static_cast<int64_t>(1e9 * static_cast<double>(chunk) / bytes_per_s));
  }
  writing_ = true;
  auto piece = std::make_shared<std::string>(out_.front().substr(0, chunk));
  asio::async_write(*master_, asio::buffer(*piece),
                    [this, piece, alive = alive_, gen = gen_](boost::system::error_code ec, std::size_t) {
                      // A write to a pty since dropped: the new pty has its own writer state.
                      if (!*alive || gen != gen_) return;
                      writing_ = false;
                      if (ec) return;
                      queued_ -= piece->size();
                      if (piece->size() == out_.front().size()) {
                        out_.pop_front();
                        queued_at_.pop_front();
                      } else {
                        out_.front().erase(0, piece->size());
                      }
                      pump();
                    });
}

void PtyEndpoint::set_stalled(bool s) {
  const bool was = stalled_;
  stalled_ = s;
  if (was && !s) {
    read_loop();
    pump();
  }
}

void PtyEndpoint::drop(double reopen_after_s) {
  close();
  out_.clear();
  queued_at_.clear();
  queued_ = 0;
  std::error_code ec;
  std::filesystem::remove(link_, ec);
  if (reopen_after_s < 0) return;
  reopen_timer_.expires_after(std::chrono::microseconds(static_cast<int64_t>(reopen_after_s * 1e6)));
  reopen_timer_.async_wait([this, alive = alive_](boost::system::error_code e) {
    if (!*alive || e) return;
    reopen();
  });
}

void PtyEndpoint::reopen() {
  if (master_) return;
  reopen_timer_.cancel();
  open();
  read_loop();
}

}  // namespace rig::sim
