#pragma once
// Smoothing and fusion of per-pair estimates (docs/physics.md §3 step 9), applied to a finished
// sequence in time order: optional centred median-3 (non-causal: offline scoring only), then a
// causal Kalman filter with state [v, accelerometer bias], predicted with the accelerometer when
// one is given (else a velocity random walk) and updated with each accepted v_raw, R from the
// coherence. Innovations beyond gate_sigma are rejected (Reject::kInnovation); after
// max_consecutive_rejects the filter re-initialises on the measurement, so it cannot lock out.
// Writes Estimate::v (and reject for innovation outliers). Pure computation, any thread.

#include <vector>

#include "rig/analysis/estimator.hpp"
#include "rig/analysis/series.hpp"

namespace rig::analysis {

struct FilterConfig {
  bool median3 = false;
  bool kalman = true;
  double vel_walk_imu = 0.05;    ///< m/s/√s, velocity process noise with the accelerometer
  double vel_walk_no_imu = 0.6;  ///< m/s/√s, without it (stand accelerations of a few m/s²)
  double bias_walk = 0.02;       ///< m/s²/√s
  double meas_floor_mps = 0.02;  ///< measurement σ floor (turbulence, residual calibration)
  double dv_dphi = 1.41;         ///< (m/s)/rad: c²/(4π·a·f), set from the estimator
  double gate_sigma = 4.0;
  int max_consecutive_rejects = 10;
};

/// `acc_x` is the accelerometer along the baseline (m/s², kit clock), or nullptr.
void apply_filter(std::vector<Estimate>& est, const FilterConfig& cfg, const Series* acc_x);

}  // namespace rig::analysis
