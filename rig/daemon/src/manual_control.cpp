#include "rig/daemon/manual_control.hpp"

#include <cstdio>
#include <random>

#include "rig/core/time.hpp"

namespace rig::daemon {

ManualControl::ManualControl(boost::asio::io_context& io, const sweep::Bench& bench, DeviceSet& devices, EventBus& bus,
                             std::function<bool()> sweep_running)
    : bench_(bench),
      dev_(devices),
      bus_(bus),
      sweep_running_(std::move(sweep_running)),
      motor_timer_(std::make_unique<boost::asio::steady_timer>(io)) {}

bool ManualControl::valid(const std::string& lease) const {
  return !lease.empty() && lease == lease_ && steady_now_s() < until_;
}

Result<nlohmann::json> ManualControl::take_lease(const std::string& who, double seconds) {
  if (sweep_running_()) return Error{Errc::kRejected, "a sweep is running; manual control needs an idle rig"};
  if (leased()) return Error{Errc::kRejected, "already leased by " + who_};
  if (!(seconds > 0 && seconds <= 600)) return Error{Errc::kInvalidArgument, "field 'seconds' must be in (0, 600]"};
  static std::mt19937_64 rng{std::random_device{}()};
  char b[33];
  std::snprintf(b, sizeof b, "%016llx%016llx", static_cast<unsigned long long>(rng()),
                static_cast<unsigned long long>(rng()));
  lease_ = b;
  who_ = who;
  until_ = steady_now_s() + seconds;
  bus_.emit("command", {{"cmd", "lease"}, {"seconds", seconds}}, who);
  return nlohmann::json{{"lease", lease_}, {"who", who}, {"seconds", seconds}};
}

Status ManualControl::release_lease(const std::string& lease) {
  if (lease != lease_ || lease_.empty()) return Error{Errc::kRejected, "not the current lease"};
  dev_.drone().stop_motors();
  lease_.clear();
  bus_.emit("command", {{"cmd", "release"}}, who_);
  return ok_status();
}

void ManualControl::jog(const std::string& lease, double x_mm, double feed_mm_min, std::function<void(Status)> done) {
  if (!valid(lease)) return done(Error{Errc::kRejected, "no valid lease (take one first; it may have expired)"});
  if (sweep_running_()) return done(Error{Errc::kRejected, "a sweep is running"});
  if (x_mm < bench_.stand.x_min_mm || x_mm > bench_.stand.x_max_mm) {
    return done(Error{Errc::kInvalidArgument, "x_mm " + std::to_string(x_mm) + " is outside the soft limits [" +
                                                  std::to_string(bench_.stand.x_min_mm) + ", " +
                                                  std::to_string(bench_.stand.x_max_mm) + "] mm"});
  }
  bus_.emit("command", {{"cmd", "jog"}, {"x_mm", x_mm}, {"feed_mm_min", feed_mm_min}}, who_);
  dev_.stand().move_to(x_mm, std::nullopt, std::min(feed_mm_min, bench_.stand.max_speed_mps * 60000), std::move(done));
}

Status ManualControl::motor_test(const std::string& lease, double thrust, double seconds) {
  if (!valid(lease)) return Error{Errc::kRejected, "no valid lease (take one first; it may have expired)"};
  if (!(thrust >= 0 && thrust <= bench_.drone.max_thrust))
    return Error{Errc::kInvalidArgument,
                 "field 'thrust' must be in [0, " + std::to_string(bench_.drone.max_thrust) + "]"};
  if (!(seconds > 0 && seconds <= 10)) return Error{Errc::kInvalidArgument, "field 'seconds' must be in (0, 10]"};
  bus_.emit("command", {{"cmd", "motor_test"}, {"thrust", thrust}, {"seconds", seconds}}, who_);
  dev_.drone().spin(thrust);
  motor_timer_->expires_after(rig::seconds(seconds));
  motor_timer_->async_wait([this](boost::system::error_code) { dev_.drone().stop_motors(); });
  return ok_status();
}

void ManualControl::stop() {
  motor_timer_->cancel();
}

nlohmann::json ManualControl::status() const {
  if (!leased()) return nullptr;
  return {{"who", who_}, {"remaining_s", until_ - steady_now_s()}};
}

}  // namespace rig::daemon
