#pragma once
// Drone trajectories for offline recordings: a stand carriage profile (static, constant velocity,
// or back and forth at constant speed with trapezoidal acceleration) plus smooth pitch and
// vertical jitter of the drone on the stand. All evaluable at any time (exact event solving needs
// positions at arbitrary instants). Units: m, s, rad. Immutable after construction: thread-safe.

#include <memory>
#include <vector>

#include "sim/acoustics/kinematics.hpp"

namespace rig::sim {

/// Carriage position along x as a function of time.
struct CarriageSample {
  double x = 0, v = 0, a = 0;
};

class CarriageProfile {
 public:
  virtual ~CarriageProfile() = default;
  virtual CarriageSample at(double t) const = 0;
};

/// Holds still at x0 until t_start, then runs x0 → x1 → x0 … at `speed` with acceleration
/// `accel` (triangular when the leg is too short to reach the speed), dwelling `dwell` at ends.
class BackAndForth final : public CarriageProfile {
 public:
  BackAndForth(double x0, double x1, double speed, double accel, double dwell, double t_start);
  CarriageSample at(double t) const override;
  double leg_duration() const { return t_leg_; }
  double peak_speed() const { return v_peak_; }

 private:
  CarriageSample leg(double tau) const;  // one leg from 0 to |x1 − x0|
  double x0_, x1_, accel_, dwell_, t_start_;
  double dist_, v_peak_, t_acc_, t_leg_;
};

class ConstantVelocity final : public CarriageProfile {
 public:
  ConstantVelocity(double x0, double v) : x0_(x0), v_(v) {}
  CarriageSample at(double t) const override { return {x0_ + v_ * t, v_, 0.0}; }

 private:
  double x0_, v_;
};

/// A smooth zero-mean random process (a damped oscillator driven by white noise) sampled at
/// 1 kHz over [0, duration], scaled so that its *rate* has exactly `rate_rms`. value(t) is the
/// integral of rate(t) (cubic Hermite between grid points).
class JitterTrack {
 public:
  JitterTrack() = default;
  JitterTrack(double rate_rms, double f0_hz, double zeta, double duration_s, uint64_t seed);
  double value(double t) const;
  double rate(double t) const;
  double accel(double t) const;

 private:
  static constexpr double kDt = 1e-3;
  std::vector<double> x_, v_;
};

struct StandGeometry {
  double height_m = 0.56;  ///< sensors above the floor, stand at rest, motors off
  double sensor_below_com_m = 0.015;
  double lift_m = 0.0;  ///< extra height while the motors spin (the stand lets it lift)
};

/// Drone on the stand: carriage x, fixed height plus lift and vertical jitter, pitch jitter.
class StandMotion final : public Motion {
 public:
  StandMotion(std::shared_ptr<const CarriageProfile> carriage, StandGeometry geometry, JitterTrack pitch,
              JitterTrack vertical);
  BodyState at(double t) const override;
  const StandGeometry& geometry() const { return g_; }

 private:
  std::shared_ptr<const CarriageProfile> carriage_;
  StandGeometry g_;
  JitterTrack pitch_, vertical_;
};

}  // namespace rig::sim
