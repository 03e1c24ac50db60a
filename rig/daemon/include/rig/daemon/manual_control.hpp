#pragma once
// Manual control of an idle rig: one lease at a time (a random token that expires), and under it
// a jog of the stand within the soft limits and a motor test within the bench's thrust limit.
//
// Threading: I/O thread only. Errors: kRejected (no valid lease, a sweep is running, already
// leased: HTTP 409), kInvalidArgument (outside the limits: 400).

#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include "rig/daemon/device_set.hpp"
#include "rig/daemon/event_bus.hpp"
#include "rig/sweep/bench.hpp"

namespace rig::daemon {

class ManualControl {
 public:
  ManualControl(boost::asio::io_context& io, const sweep::Bench& bench, DeviceSet& devices, EventBus& bus,
                std::function<bool()> sweep_running);

  /// A lease for `seconds` (0, 600]: {"lease", "who", "seconds"}.
  Result<nlohmann::json> take_lease(const std::string& who, double seconds);
  Status release_lease(const std::string& lease);
  /// Jog the stand to x_mm (soft limits checked) at feed mm/min (capped at the bench's speed).
  void jog(const std::string& lease, double x_mm, double feed_mm_min, std::function<void(Status)> done);
  /// Spin the motors at `thrust` (≤ the bench's max) for `seconds` (≤ 10).
  Status motor_test(const std::string& lease, double thrust, double seconds);
  /// Ends a motor test early (the caller stops the motors).
  void stop();

  bool leased() const { return valid(lease_); }
  const std::string& holder() const { return who_; }
  /// {"who", "remaining_s"} while leased, else null.
  nlohmann::json status() const;

 private:
  bool valid(const std::string& lease) const;
  const sweep::Bench& bench_;
  DeviceSet& dev_;
  EventBus& bus_;
  std::function<bool()> sweep_running_;
  std::string lease_, who_;
  double until_ = 0;
  std::unique_ptr<boost::asio::steady_timer> motor_timer_;
};

}  // namespace rig::daemon
