#include "sim/acoustics/motion_profiles.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/acoustics/rng.hpp"

namespace rig::sim {

BackAndForth::BackAndForth(double x0, double x1, double speed, double accel, double dwell, double t_start)
    : x0_(x0), x1_(x1), accel_(accel), dwell_(dwell), t_start_(t_start) {
  if (!(speed > 0) || !(accel > 0)) throw std::invalid_argument("speed and acceleration must be > 0");
  dist_ = std::abs(x1 - x0);
  if (dist_ <= 0) throw std::invalid_argument("back-and-forth needs two distinct positions");
  v_peak_ = std::min(speed, std::sqrt(dist_ * accel));
  t_acc_ = v_peak_ / accel;
  t_leg_ = 2 * t_acc_ + (dist_ - v_peak_ * t_acc_) / v_peak_;
}

CarriageSample BackAndForth::leg(double tau) const {
  if (tau <= 0) return {0, 0, 0};
  if (tau >= t_leg_) return {dist_, 0, 0};
  if (tau < t_acc_) return {0.5 * accel_ * tau * tau, accel_ * tau, accel_};
  const double t_dec = t_leg_ - t_acc_;
  if (tau <= t_dec) return {0.5 * v_peak_ * t_acc_ + v_peak_ * (tau - t_acc_), v_peak_, 0};
  const double r = t_leg_ - tau;
  return {dist_ - 0.5 * accel_ * r * r, accel_ * r, -accel_};
}

CarriageSample BackAndForth::at(double t) const {
  const double dir = x1_ > x0_ ? 1.0 : -1.0;
  if (t <= t_start_) return {x0_, 0, 0};
  const double period = 2 * (t_leg_ + dwell_);
  double u = std::fmod(t - t_start_, period);
  if (u < t_leg_ + dwell_) {
    const auto s = leg(u);
    return {x0_ + dir * s.x, dir * s.v, dir * s.a};
  }
  const auto s = leg(u - t_leg_ - dwell_);
  return {x1_ - dir * s.x, -dir * s.v, -dir * s.a};
}

JitterTrack::JitterTrack(double rate_rms, double f0, double zeta, double duration, uint64_t seed) {
  const auto n = static_cast<std::size_t>(std::ceil(duration / kDt)) + 3;
  x_.assign(n, 0.0);
  v_.assign(n, 0.0);
  if (rate_rms <= 0) return;
  Rng rng(seed);
  const double w0 = 2 * M_PI * f0;
  // Integrate on a finer step for stability, record every kDt; start from a warmed-up state.
  const int sub = 10;
  const double h = kDt / sub;
  double x = 0, v = 0;
  auto step = [&]() {
    for (int s = 0; s < sub; ++s) {
      const double a = -2 * zeta * w0 * v - w0 * w0 * x;
      v += a * h + rng.normal() * std::sqrt(h);
      x += v * h;
    }
  };
  for (int k = 0; k < static_cast<int>(5.0 / (zeta * f0) / kDt); ++k) step();
  double ss = 0;
  for (std::size_t k = 0; k < n; ++k) {
    step();
    x_[k] = x;
    v_[k] = v;
    ss += v * v;
  }
  const double scale = rate_rms / std::sqrt(ss / static_cast<double>(n));
  for (std::size_t k = 0; k < n; ++k) {
    x_[k] *= scale;
    v_[k] *= scale;
  }
}

double JitterTrack::value(double t) const {
  if (x_.empty()) return 0;
  const double u = std::clamp(t / kDt, 0.0, static_cast<double>(x_.size() - 2));
  const auto k = static_cast<std::size_t>(u);
  const double s = u - static_cast<double>(k);
  const double h00 = 2 * s * s * s - 3 * s * s + 1, h10 = s * s * s - 2 * s * s + s;
  const double h01 = -2 * s * s * s + 3 * s * s, h11 = s * s * s - s * s;
  return h00 * x_[k] + h10 * kDt * v_[k] + h01 * x_[k + 1] + h11 * kDt * v_[k + 1];
}

double JitterTrack::rate(double t) const {
  if (v_.empty()) return 0;
  const double u = std::clamp(t / kDt, 0.0, static_cast<double>(v_.size() - 2));
  const auto k = static_cast<std::size_t>(u);
  const double s = u - static_cast<double>(k);
  return v_[k] + s * (v_[k + 1] - v_[k]);
}

double JitterTrack::accel(double t) const {
  if (v_.empty()) return 0;
  const double u = std::clamp(t / kDt, 0.0, static_cast<double>(v_.size() - 2));
  const auto k = static_cast<std::size_t>(u);
  return (v_[k + 1] - v_[k]) / kDt;
}

StandMotion::StandMotion(std::shared_ptr<const CarriageProfile> carriage, StandGeometry g, JitterTrack pitch,
                         JitterTrack vertical)
    : carriage_(std::move(carriage)), g_(g), pitch_(std::move(pitch)), vertical_(std::move(vertical)) {}

BodyState StandMotion::at(double t) const {
  const CarriageSample c = carriage_->at(t);
  BodyState b;
  b.pos = {c.x, 0.0, g_.height_m + g_.sensor_below_com_m + g_.lift_m + vertical_.value(t)};
  b.vel = {c.v, 0.0, vertical_.rate(t)};
  b.acc = {c.a, 0.0, vertical_.accel(t)};
  b.pitch = pitch_.value(t);
  b.pitch_rate = pitch_.rate(t);
  b.pitch_acc = pitch_.accel(t);
  return b;
}

}  // namespace rig::sim
