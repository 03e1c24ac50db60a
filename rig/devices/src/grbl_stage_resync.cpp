// GrblLinearStage's resynchronisation (grbl_linear_stage.hpp): the `$$` check after every banner,
// and the settle after a feed hold. Both go out ahead of whatever callers queued meanwhile.
#include <algorithm>
#include <cmath>

#include "rig/devices/grbl_linear_stage.hpp"

namespace rig::devices {
namespace g = protocols::grbl;

void GrblLinearStage::read_settings(Done done, bool may_write) {
  Requests::Request r;
  r.label = "$$";
  r.send = [this] {
    reading_.clear();
    reading_settings_ = true;
    link_->write("$$\n");
  };
  r.timeout_s = cfg_.command_timeout_s;
  r.done = [this, done = std::move(done), may_write](Status s) mutable {
    reading_settings_ = false;
    if (!s) return done(std::move(s));
    settings_ = std::exchange(reading_, {});
    settings_read(std::move(done), may_write);
  };
  requests_.push_front(std::move(r));
}

void GrblLinearStage::settings_read(Done done, bool may_write) {
  auto differ = g::compare_settings(settings_, cfg_.expected);
  if (!differ.empty() && may_write) {
    // $22 (homing) first: Grbl refuses $20=1 (soft limits) while homing is off (error:10).
    std::stable_partition(differ.begin(), differ.end(),
                          [](const g::SettingMismatch& m) { return m.number == g::setting::kHoming; });
    return write_settings(std::move(differ), std::move(done));
  }
  const Status verdict = settings_verdict();
  if (!verdict) requests_.fail_all(verdict.error());  // nothing queued reaches a misconfigured controller
  done(verdict);
}

void GrblLinearStage::write_settings(std::vector<g::SettingMismatch> todo, Done done) {
  if (todo.empty()) return read_settings(std::move(done), false);  // read them back
  const g::SettingMismatch m = todo.front();
  todo.erase(todo.begin());
  Requests::Request r;
  r.label = g::format_setting(m.number, m.want);
  r.send = [this, line = r.label] { link_->write(line + "\n"); };
  r.timeout_s = cfg_.command_timeout_s;
  r.done = [this, todo = std::move(todo), done = std::move(done)](Status s) mutable {
    if (!s) {
      settings_fault_ = "could not write the bench's settings: " + s.error().message;
      fault(settings_fault_);
      requests_.fail_all(Error{Errc::kRejected, health_.reason});
      return done(Error{Errc::kRejected, health_.reason});
    }
    write_settings(std::move(todo), std::move(done));
  };
  requests_.push_front(std::move(r));
}

Status GrblLinearStage::settings_verdict() {
  const auto differ = g::compare_settings(settings_, cfg_.expected);
  if (differ.empty()) {
    settings_fault_.clear();
    eeprom_lost_ = false;
    return ok_status();
  }
  std::string why = "settings differ from the bench: ";
  for (std::size_t i = 0; i < differ.size(); ++i) why += (i ? ", " : "") + g::describe(differ[i]);
  if (eeprom_lost_) why += "; the controller reported error:7 (EEPROM read failed, defaults restored)";
  settings_fault_ = why;
  fault(why + "; motion refused until they match and the stand is reset");
  return Error{Errc::kRejected, health_.reason};
}

Status GrblLinearStage::motion_refused() const {
  if (settings_fault_.empty()) return ok_status();
  return Error{Errc::kRejected, "stand: " + settings_fault_ + "; motion refused"};
}

double GrblLinearStage::motion_timeout_s(double x, std::optional<double> z, double feed) const {
  const double dx = std::fabs(x - state_.x_mm), dz = z ? std::fabs(*z - state_.z_mm) : 0.0;
  const double dist = std::hypot(dx, dz);
  if (dist <= 0) return 2.0;
  // Grbl limits the move's rate and acceleration so that no axis exceeds its own (planner.c):
  // along the move, each axis allows its limit divided by its share of the distance.
  auto along = [&](int base) {
    double lim = 1e30;
    const double share[] = {dx / dist, dz / dist};
    const int axis[] = {0, 2};
    for (int i = 0; i < 2; ++i) {
      const auto it = settings_.find(base + axis[i]);
      if (share[i] > 0 && it != settings_.end() && it->second > 0) lim = std::min(lim, it->second / share[i]);
    }
    return lim;
  };
  const double rate_mm_s = std::min(feed, along(g::setting::kMaxRate)) / 60.0;
  const double accel = along(g::setting::kAccel);
  double t = dist / rate_mm_s;  // no acceleration known: constant speed
  if (accel < 1e29) {
    const double ramp = rate_mm_s * rate_mm_s / accel;  // distance to reach the rate and stop again
    t = dist >= ramp ? dist / rate_mm_s + rate_mm_s / accel : 2.0 * std::sqrt(dist / accel);
  }
  return t * 1.25 + 2.0;
}

void GrblLinearStage::feed_hold() {
  link_->write(std::string(1, static_cast<char>(g::rt::kFeedHold)));
  const bool settle_now = !settling_ && !on_banner_ && link_->is_open();  // else a reset is on its way
  if (settle_now) {
    // Held before the failures below: a caller that asks again from its callback waits.
    settling_ = true;
    reports_before_hold_ = reports_seen_ + (polls_sent_ > reports_seen_ ? 1 : 0);
    health_ = {HealthLevel::kDegraded, "stand: settling after a feed hold (queued lines are dropped by a soft reset)"};
    requests_.hold();
  }
  requests_.fail_all(Error{Errc::kCancelled, "stand: feed hold"});
  if (!settle_now) return;
  // Hold:0 comes once the carriage has decelerated at $120 from its current rate.
  const auto a = settings_.find(g::setting::kAccel);
  const double decel_s = a != settings_.end() && a->second > 0 ? state_.feed_mm_min / 60.0 / a->second : 2.0;
  settle_timer_.expires_after(rig::seconds(decel_s + 1.0 + 2 * cfg_.poll_period_s));
  settle_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (!ec && *alive && settling_) settle();  // no Hold:0 seen: reset anyway (may be ALARM:3)
  });
}

void GrblLinearStage::on_status_for_settle(const g::Status& s) {
  if (reports_seen_ <= reports_before_hold_) return;
  const bool stopped = (s.state == "Hold" && s.substate == 0) || s.state == "Idle" || s.state == "Alarm";
  if (stopped) settle();
}

void GrblLinearStage::settle() {
  settling_ = false;
  settle_resetting_ = true;  // until the verdict: still no resync needed from outside
  settle_timer_.cancel();
  soft_reset(
      [this](Status s) {
        settle_resetting_ = false;
        // A reset from Hold:0 keeps the machine position and raises no alarm, and the banner and
        // `$$` resynchronised the line: the stand is fine. ALARM:3 (still moving) left it
        // Inactive and faulted: home again.
        if (!s) return requests_.fail_all(s.error());  // what waited would meet a dead line
        if (lifecycle_ == Lifecycle::kActive) health_ = {};
      },
      "no banner within 3 s of the soft reset that settles a feed hold");
}

}  // namespace rig::devices
