#pragma once
// Whole-log processing shared by rig-estimate, the benchmarks and (later) rigd's per-point
// metrics: stream a Red Swallow log through the parser and the estimator, filter, and score
// both methods against ground truth. Blocking on the given stream; no other I/O.

#include <iosfwd>
#include <stdexcept>
#include <vector>

#include "protocols/redswallow.hpp"
#include "rig/analysis/estimator.hpp"
#include "rig/analysis/filter.hpp"
#include "rig/analysis/scoring.hpp"
#include "rig/analysis/series.hpp"

namespace rig::analysis {

/// Input problems that make a log unusable (no records, no IQ content, unknown sensors).
struct LogError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct PipelineOptions {
  EstimatorConfig estimator;
  FilterConfig filter;
  const Series* gyro_y = nullptr;  ///< rad/s, for v += ω·h
  const Series* acc_x = nullptr;   ///< m/s², for the Kalman prediction
};

struct PipelineResult {
  protocols::RsHeader header;
  std::vector<Estimate> estimates;
  EstimatorStats stats;
  protocols::RsParserStats parse;
  std::vector<protocols::RsError> errors;  ///< the first 50 malformed lines
  double sample_rate_hz = 0, speed_of_sound = 0, carrier_hz = 0;
};

/// Throws LogError when the log cannot give velocities; malformed lines are skipped and listed.
PipelineResult estimate_log(std::istream& log, const PipelineOptions& opt);

struct MethodScores {
  Score paper;     ///< paper method, its own |v| ≤ 2 m/s acceptance
  Score raw;       ///< batrig per pair, accepted
  Score filtered;  ///< batrig after smoothing/fusion, every pair with a value
};
MethodScores score_methods(const std::vector<Estimate>& est, const Series& truth);

}  // namespace rig::analysis
