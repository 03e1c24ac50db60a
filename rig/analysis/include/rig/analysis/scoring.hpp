#pragma once
// Scoring estimates against ground truth (docs/physics.md §4): the reference is interpolated at each
// estimate's epoch, a residual time shift is searched over ±max_shift in `step`, and metrics are
// reported at zero shift and at the best shift, over all finite estimates and over accepted ones.
// MSE is in (m/s)², RMSE in m/s. Pure computation, any thread.

#include <cstddef>
#include <vector>

#include "rig/analysis/series.hpp"

namespace rig::analysis {

struct Metrics {
  std::size_t n = 0;
  double mse = 0, rmse = 0, bias = 0, std = 0;  ///< (m/s)², m/s, m/s, m/s; NaN when n = 0
};

struct Score {
  double best_shift_s = 0;  ///< estimate time + shift best matches the truth
  std::size_t total = 0, rejected = 0;
  Metrics all_zero, accepted_zero, all_best, accepted_best;
};

struct Sample {
  double t = 0, v = 0;
  bool accepted = true;
};

/// What every report of a score shows — rigd's console and summary table, the stored metrics
/// rows, the REST API and the page alike: the accepted estimates at the best residual shift (the
/// headline MSE), the same estimates at zero shift beside it, and the rejections over all.
struct Headline {
  Metrics best;               ///< accepted estimates at the best shift; best.mse is the headline
  double mse_zero_shift = 0;  ///< accepted estimates at zero shift, (m/s)²
  double shift_s = 0;         ///< the best residual shift [s]
  std::size_t total = 0, rejected = 0;
  double rejection_rate() const { return total ? static_cast<double>(rejected) / static_cast<double>(total) : 0; }
};
Headline headline(const Score& s);

/// Truth gaps longer than `max_gap_s` (mocap dropouts) are not interpolated across: samples
/// there are left out of the metrics.
Metrics metrics(const std::vector<Sample>& s, const Series& truth, double shift, bool accepted_only,
                double max_gap_s = 0.1);
Score score(const std::vector<Sample>& s, const Series& truth, double max_shift_s = 0.05, double step_s = 0.001,
            double max_gap_s = 0.1);

}  // namespace rig::analysis
