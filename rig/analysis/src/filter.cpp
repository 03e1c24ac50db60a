#include "rig/analysis/filter.hpp"

#include <algorithm>
#include <cmath>

namespace rig::analysis {
namespace {

// The usable raw velocities (NaN elsewhere), each replaced by the median of it and its usable
// neighbours when asked: a single wild pair cannot pull the filter.
std::vector<double> measurements(const std::vector<Estimate>& est, bool median3) {
  auto usable = [](const Estimate& e) {
    return (e.accepted() || e.reject == Reject::kCalibrating) && std::isfinite(e.v_raw);
  };
  std::vector<double> z(est.size(), NAN);
  for (std::size_t i = 0; i < est.size(); ++i)
    if (usable(est[i])) z[i] = est[i].v_raw;
  if (!median3) return z;
  std::vector<double> m = z;
  for (std::size_t i = 0; i < est.size(); ++i) {
    if (std::isnan(z[i])) continue;
    std::size_t p = i, n = i;
    while (p > 0 && std::isnan(z[--p])) {
    }
    while (n + 1 < est.size() && std::isnan(z[++n])) {
    }
    if (p == i || n == i || std::isnan(z[p]) || std::isnan(z[n])) continue;
    const double a = z[p], b = z[i], c = z[n];
    m[i] = std::max(std::min(a, b), std::min(std::max(a, b), c));
  }
  return m;
}

// State [v, accelerometer bias] with its covariance; predicted with the accelerometer's
// velocity increment when there is one.
struct VelocityKalman {
  double v = 0, b = 0, p00 = 0.05, p01 = 0, p11 = 0.01;
  int rejects = 0;

  void predict(double dt, std::optional<double> dv, const FilterConfig& cfg) {
    const double walk = dv ? cfg.vel_walk_imu : cfg.vel_walk_no_imu;
    if (dv) v += *dv - b * dt;
    const double f01 = dv ? -dt : 0.0;
    const double n00 = p00 + 2 * f01 * p01 + f01 * f01 * p11 + walk * walk * dt;
    const double n01 = p01 + f01 * p11;
    const double n11 = p11 + cfg.bias_walk * cfg.bias_walk * dt;
    p00 = n00;
    p01 = n01;
    p11 = n11;
  }

  // Measurement z with noise variance r, gated at gate_sigma; after max_consecutive_rejects in a
  // row the filter, not the data, was wrong: re-initialise on the measurement.
  void update(Estimate& e, double z, double r, const FilterConfig& cfg) {
    const double innov = z - v;
    const double s = p00 + r;
    const bool outside = std::abs(innov) > cfg.gate_sigma * std::sqrt(s);
    if (outside && e.reject != Reject::kCalibrating && rejects < cfg.max_consecutive_rejects) {
      e.reject = Reject::kInnovation;
      ++rejects;
    } else if (rejects >= cfg.max_consecutive_rejects && outside) {
      v = z;
      p00 = r;
      p01 = 0;
      rejects = 0;
    } else {
      const double k0 = p00 / s, k1 = p01 / s;
      v += k0 * innov;
      b += k1 * innov;
      const double q00 = (1 - k0) * p00, q01 = (1 - k0) * p01, q11 = p11 - k1 * p01;
      p00 = q00;
      p01 = q01;
      p11 = q11;
      rejects = 0;
    }
  }
};

// Measurement noise from the pair's coherence ρ: phase σ² = (1−ρ²)/ρ²/8, scaled to velocity,
// plus a floor.
double measurement_var(const Estimate& e, const FilterConfig& cfg) {
  const double rho = std::clamp(e.coherence, 0.05, 0.9999);
  const double sig_phi = std::sqrt((1 - rho * rho) / (rho * rho) / 8.0);
  return std::pow(cfg.dv_dphi * sig_phi, 2) + cfg.meas_floor_mps * cfg.meas_floor_mps;
}

}  // namespace

void apply_filter(std::vector<Estimate>& est, const FilterConfig& cfg, const Series* acc) {
  const std::vector<double> z = measurements(est, cfg.median3);
  if (!cfg.kalman) {
    for (std::size_t i = 0; i < est.size(); ++i) est[i].v = std::isnan(z[i]) ? est[i].v_raw : z[i];
    return;
  }
  std::optional<VelocityKalman> kf;
  double t_prev = 0;
  for (std::size_t i = 0; i < est.size(); ++i) {
    Estimate& e = est[i];
    if (!kf) {  // starts at the first usable measurement
      if (std::isnan(z[i])) continue;
      kf.emplace();
      kf->v = z[i];
      t_prev = e.t_s;
      e.v = kf->v;
      continue;
    }
    const double dt = std::max(0.0, e.t_s - t_prev);
    t_prev = e.t_s;
    kf->predict(dt, acc ? acc->integral(e.t_s - dt, e.t_s) : std::nullopt, cfg);
    if (!std::isnan(z[i])) kf->update(e, z[i], measurement_var(e, cfg), cfg);
    e.v = kf->v;
  }
}

}  // namespace rig::analysis
