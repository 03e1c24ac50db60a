#pragma once
// systemd's service notification (sd_notify(3)) for rigd as a Type=notify unit: READY=1 once the
// API listens and the devices are being brought up, STATUS= lines a `systemctl status` shows,
// STOPPING=1 when a stop begins, and WATCHDOG=1 from the I/O thread every half of the unit's
// WatchdogSec, so a wedged I/O thread (not merely a busy host: the interval is seconds) gets
// rigd restarted. Without $NOTIFY_SOCKET (not under systemd) every call does nothing.
// Threading: I/O thread only. Errors: none to the caller (a lost notification is logged).

#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

namespace rig::daemon {

class ServiceNotifier {
 public:
  explicit ServiceNotifier(boost::asio::io_context& io);
  ~ServiceNotifier();
  /// READY=1 with a status line; starts the watchdog pings when the unit asked for them.
  void ready(const std::string& status);
  void status(const std::string& status);
  /// STOPPING=1; the watchdog keeps pinging until stop_watchdog() (the stop takes time).
  void stopping(const std::string& status);
  void stop_watchdog();
  /// The ping interval [s] (half of WATCHDOG_USEC), 0 when the unit has no watchdog.
  double watchdog_interval_s() const { return interval_s_; }

 private:
  void send(const std::string& state);
  void arm();
  boost::asio::steady_timer timer_;
  double interval_s_ = 0;
  bool pinging_ = false;
};

}  // namespace rig::daemon
