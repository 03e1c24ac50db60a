#include "rig/daemon/service_notify.hpp"

#include <systemd/sd-daemon.h>

#include <chrono>

#include "rig/log/log.hpp"

namespace rig::daemon {

ServiceNotifier::ServiceNotifier(boost::asio::io_context& io) : timer_(io) {
  uint64_t usec = 0;
  // unset_environment = 0: the variables stay (rig-sim inherits them, harmless: the unit has
  // NotifyAccess=main and rig-sim sends nothing).
  if (sd_watchdog_enabled(0, &usec) > 0) interval_s_ = static_cast<double>(usec) / 2e6;
}

ServiceNotifier::~ServiceNotifier() {
  stop_watchdog();
}

void ServiceNotifier::send(const std::string& state) {
  const int r = sd_notify(0, state.c_str());
  if (r < 0) log::get("rigd")->warn("sd_notify '{}' failed: {}", state.substr(0, state.find('\n')), r);
}

void ServiceNotifier::ready(const std::string& status) {
  send("READY=1\nSTATUS=" + status);
  if (interval_s_ > 0 && !pinging_) {
    pinging_ = true;
    arm();
  }
}

void ServiceNotifier::status(const std::string& status) {
  send("STATUS=" + status);
}

void ServiceNotifier::stopping(const std::string& status) {
  send("STOPPING=1\nSTATUS=" + status);
}

void ServiceNotifier::stop_watchdog() {
  pinging_ = false;
  timer_.cancel();
}

void ServiceNotifier::arm() {
  timer_.expires_after(std::chrono::microseconds(static_cast<int64_t>(interval_s_ * 1e6)));
  timer_.async_wait([this](boost::system::error_code ec) {
    if (ec || !pinging_) return;
    send("WATCHDOG=1");
    arm();
  });
}

}  // namespace rig::daemon
