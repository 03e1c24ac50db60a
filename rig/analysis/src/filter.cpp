#include "rig/analysis/filter.hpp"

#include <algorithm>
#include <cmath>

namespace rig::analysis {

void apply_filter(std::vector<Estimate>& est, const FilterConfig& cfg, const Series* acc) {
  auto usable = [](const Estimate& e) {
    return (e.accepted() || e.reject == Reject::kCalibrating) && std::isfinite(e.v_raw);
  };
  std::vector<double> z(est.size(), NAN);
  for (std::size_t i = 0; i < est.size(); ++i)
    if (usable(est[i])) z[i] = est[i].v_raw;
  if (cfg.median3) {
    std::vector<double> m = z;
    for (std::size_t i = 0; i < est.size(); ++i) {
      if (std::isnan(z[i])) continue;
      std::size_t p = i, n = i;
      while (p > 0 && std::isnan(z[--p])) {
      }
      while (n + 1 < est.size() && std::isnan(z[++n])) {
      }
      if (p == i || n == i || std::isnan(z[p]) || std::isnan(z[n])) continue;
      double a = z[p], b = z[i], c = z[n];
      m[i] = std::max(std::min(a, b), std::min(std::max(a, b), c));
    }
    z = m;
  }
  if (!cfg.kalman) {
    for (std::size_t i = 0; i < est.size(); ++i) est[i].v = std::isnan(z[i]) ? est[i].v_raw : z[i];
    return;
  }
  bool init = false;
  double v = 0, b = 0, p00 = 1, p01 = 0, p11 = 0.01, t_prev = 0;
  int rejects = 0;
  for (std::size_t i = 0; i < est.size(); ++i) {
    Estimate& e = est[i];
    if (!init) {
      if (std::isnan(z[i])) continue;
      v = z[i];
      b = 0;
      p00 = 0.05;
      p01 = 0;
      p11 = 0.01;
      t_prev = e.t_s;
      init = true;
      e.v = v;
      continue;
    }
    const double dt = std::max(0.0, e.t_s - t_prev);
    t_prev = e.t_s;
    // Predict.
    std::optional<double> dv = acc ? acc->integral(e.t_s - dt, e.t_s) : std::nullopt;
    const double walk = dv ? cfg.vel_walk_imu : cfg.vel_walk_no_imu;
    if (dv) v += *dv - b * dt;
    const double f01 = dv ? -dt : 0.0;
    const double n00 = p00 + 2 * f01 * p01 + f01 * f01 * p11 + walk * walk * dt;
    const double n01 = p01 + f01 * p11;
    const double n11 = p11 + cfg.bias_walk * cfg.bias_walk * dt;
    p00 = n00;
    p01 = n01;
    p11 = n11;
    if (!std::isnan(z[i])) {
      const double rho = std::clamp(e.coherence, 0.05, 0.9999);
      const double sig_phi = std::sqrt((1 - rho * rho) / (rho * rho) / 8.0);
      const double r = std::pow(cfg.dv_dphi * sig_phi, 2) + cfg.meas_floor_mps * cfg.meas_floor_mps;
      const double innov = z[i] - v;
      const double s = p00 + r;
      if (std::abs(innov) > cfg.gate_sigma * std::sqrt(s) && e.reject != Reject::kCalibrating &&
          rejects < cfg.max_consecutive_rejects) {
        e.reject = Reject::kInnovation;
        ++rejects;
      } else if (rejects >= cfg.max_consecutive_rejects && std::abs(innov) > cfg.gate_sigma * std::sqrt(s)) {
        v = z[i];  // re-initialise: the filter, not the data, was wrong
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
    e.v = v;
  }
}

}  // namespace rig::analysis
