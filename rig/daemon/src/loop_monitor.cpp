#include "rig/daemon/loop_monitor.hpp"

#include <algorithm>
#include <chrono>

#include "rig/core/time.hpp"

namespace rig::daemon {

LoopMonitor::LoopMonitor(boost::asio::io_context& io) : timer_(std::make_unique<boost::asio::steady_timer>(io)) {}

void LoopMonitor::start() {
  if (running_) return;
  running_ = true;
  timer_->expires_after(seconds(kPeriodS));
  arm();
}

void LoopMonitor::stop() {
  running_ = false;
  timer_->cancel();
}

void LoopMonitor::arm() {
  timer_->async_wait([this](boost::system::error_code ec) {
    if (ec || !running_) return;
    const auto due = timer_->expiry();
    const double late = std::max(0.0, std::chrono::duration<double>(std::chrono::steady_clock::now() - due).count());
    max_ = std::max(max_, late);
    sum_ += late;
    ++n_;
    for (std::size_t i = 0; i < counts_.size(); ++i)
      if (i == kBuckets.size() || late <= kBuckets[i]) ++counts_[i];
    // Due on the grid after now, so a long stall counts once, not as a burst of late firings.
    auto next = due + seconds(kPeriodS);
    while (next <= std::chrono::steady_clock::now()) next += seconds(kPeriodS);
    timer_->expires_at(next);
    arm();
  });
}

}  // namespace rig::daemon
