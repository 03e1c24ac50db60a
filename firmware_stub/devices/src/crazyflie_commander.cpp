// The simulated Crazyflie's commander and supervisor motor path (protocols/docs/crtp-notes.md §5):
// RPYT (port 3) and generic setpoints (port 7) at CRTP priority, the high-level commander's
// null setpoints at 100 Hz while nothing outranks it, notify-setpoint-stop handing back to it,
// the supervisor's watchdog (level out after 500 ms, lock after 2000 ms, while flying), the
// e-stop watchdog, and motorPowerSet below all of it.
#include <algorithm>
#include <cmath>

#include "crazyflie_bytes.hpp"
#include "sim/devices/crazyflie_device.hpp"

namespace rig::sim {
namespace crtp = protocols::crtp;
using crtp::Packet;
using namespace cfbytes;
namespace C = crtp::commander;

namespace {
constexpr double kFlyingHysteresisS = 2.0;  // supervisor.c IS_FLYING_HYSTERESIS_THRESHOLD
}

void Crazyflie::rpyt_port(const Packet& p) {
  if (p.channel != C::kRpytChannel || p.data.size() < C::kRpytSize) return;
  const double raw = le<uint16_t>(p.data, 12);
  // crtp_commander_rpyt.c: thrust stays locked until one setpoint with thrust 0 arrives.
  if (priority_ == C::kPriorityDisable) thrust_locked_ = true;
  if (raw == 0) thrust_locked_ = false;
  crtp::Setpoint sp;
  sp.roll = sp.pitch = crtp::Setpoint::Mode::kAbs;  // level: roll, pitch 0
  sp.yaw = crtp::Setpoint::Mode::kVelocity;
  sp.thrust = thrust_locked_ || raw < C::kMinThrust ? 0.0 : std::min(raw, C::kMaxThrust);
  apply_setpoint(sp, C::kPriorityCrtp);
}

void Crazyflie::generic_port(const Packet& p) {
  namespace G = crtp::generic;
  if (p.channel == G::kSetpointChannel) {
    const auto sp = crtp::decode_generic_setpoint(p.data);
    if (!sp) return reboot();  // the decoder's ASSERT on the payload size resets the MCU
    return apply_setpoint(*sp, C::kPriorityCrtp);
  }
  if (p.channel == G::kMetaChannel && first_byte(p) == G::kNotifySetpointsStop) {
    if (p.data.size() != 5) return reboot();
    // commanderRelaxPriority(): the high-level commander's null setpoints are taken again (the
    // milliseconds are ignored since firmware 2022.01).
    priority_ = C::kPriorityHighLevel;
  }
}

// commanderSetSetpoint(): a lower priority than the active one is dropped, timestamp and all.
void Crazyflie::apply_setpoint(const crtp::Setpoint& sp, int priority) {
  if (priority < priority_) return;
  setpoint_ = sp;
  setpoint_t_ = time_.now();
  priority_ = priority;
  update_motors(setpoint_t_);
}

// The high-level commander, idle (no trajectory): a null setpoint every 10 ms while the drone can
// fly and nothing of higher priority holds the commander.
void Crazyflie::high_level_feed() {
  if (priority_ <= C::kPriorityHighLevel && armed_ && !locked_) apply_setpoint(crtp::Setpoint{}, C::kPriorityHighLevel);
}

// What the controller makes of the setpoint on a stand that holds the drone: a setpoint without
// a z mode passes its thrust through (RPYT, manual); one that controls z (hover, velocity,
// position) runs the motors at the hover thrust; the null setpoint stops them.
double Crazyflie::commanded_ratio() const {
  if (setpoint_.stop()) return 0.0;
  if (setpoint_.z == crtp::Setpoint::Mode::kDisable) return setpoint_.thrust;
  return cfg_.hover_thrust * 65535;
}

void Crazyflie::update_motors(double now) {
  // Supervisor: the e-stop watchdog, then the setpoint watchdog (only while flying; levelling
  // out after 500 ms keeps z and thrust, so only the lock changes the motors here).
  if (estop_wd_armed_ && now - estop_wd_last_ > crtp::kEmergencyStopWatchdogMs / 1000.0) lock();
  const double age = now - setpoint_t_;
  // WarningLevelOut has no way to Landed: once in it, only a fresh setpoint or the lock ends it.
  if (age <= C::kWatchdogStabilizeMs / 1000.0) {
    level_out_ = false;
  } else if (flying_) {
    level_out_ = true;
  }
  if ((flying_ || level_out_) && age > C::kWatchdogShutdownMs / 1000.0) lock();
  const bool allowed = armed_ && !locked_;
  const double cmd = allowed ? commanded_ratio() : 0.0;
  for (std::size_t i = 0; i < 4; ++i) motor_ratio_[i] = std::clamp(cmd, 0.0, 65535.0);
  // motorPowerSet sits below the supervisor: it applies whatever the state.
  const int en = static_cast<int>(param("motorPowerSet", "enable"));
  if (en == 1) {
    for (std::size_t i = 0; i < 4; ++i) motor_ratio_[i] = param("motorPowerSet", "m" + std::to_string(i + 1));
  } else if (en >= 2) {
    motor_ratio_.fill(param("motorPowerSet", "m1"));
  }
  double mean = 0;
  for (double r : motor_ratio_) mean += r / 65535.0 / 4;
  // isFlying: any motor above idle (0 on a CF2.1) within the last 2 s.
  if (*std::max_element(motor_ratio_.begin(), motor_ratio_.end()) > 0) last_spin_t_ = now;
  flying_ = now - last_spin_t_ < kFlyingHysteresisS;
  if (std::abs(mean - thrust_) > 1e-9) {
    thrust_ = mean;
    world_.set_thrust(now, mean);
  }
}

// An ASSERT: motors stop, the MCU resets; the radio hears nothing while it boots. Parameters
// come back at their initial values, log blocks are gone, the supervisor starts over.
void Crazyflie::reboot() {
  ++reboots_;
  blocks_.clear();
  params_ = param_table();
  priority_ = C::kPriorityDisable;
  setpoint_ = {};
  thrust_locked_ = true;
  armed_ = true;  // auto-arming
  locked_ = estop_wd_armed_ = false;
  last_spin_t_ = -1e9;
  flying_ = level_out_ = false;
  setpoint_t_ = time_.now();
  dead_until_ = time_.now() + kBootS;
  update_motors(time_.now());
}

}  // namespace rig::sim
