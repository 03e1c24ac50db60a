#include "rig/analysis/scoring.hpp"

#include <cmath>
#include <limits>

namespace rig::analysis {

Metrics metrics(const std::vector<Sample>& s, const Series& truth, double shift, bool accepted_only, double max_gap) {
  Metrics m;
  double se = 0, sum = 0, sum2 = 0;
  for (const auto& x : s) {
    if ((accepted_only && !x.accepted) || !std::isfinite(x.v)) continue;
    auto ref = truth.at(x.t + shift, max_gap);
    if (!ref) continue;
    const double e = x.v - *ref;
    se += e * e;
    sum += e;
    sum2 += e * e;
    ++m.n;
  }
  if (m.n == 0) {
    m.mse = m.rmse = m.bias = m.std = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  const double n = static_cast<double>(m.n);
  m.mse = se / n;
  m.rmse = std::sqrt(m.mse);
  m.bias = sum / n;
  m.std = std::sqrt(std::max(0.0, sum2 / n - m.bias * m.bias));
  return m;
}

Score score(const std::vector<Sample>& s, const Series& truth, double max_shift, double step, double max_gap) {
  Score r;
  r.total = s.size();
  for (const auto& x : s) r.rejected += x.accepted ? 0 : 1;
  r.all_zero = metrics(s, truth, 0.0, false, max_gap);
  r.accepted_zero = metrics(s, truth, 0.0, true, max_gap);
  double best = std::numeric_limits<double>::infinity();
  const int steps = static_cast<int>(std::lround(max_shift / step));
  for (int k = -steps; k <= steps; ++k) {
    const double sh = k * step;
    const Metrics m = metrics(s, truth, sh, true, max_gap);
    if (m.n > 0 && m.mse < best) {
      best = m.mse;
      r.best_shift_s = sh;
      r.accepted_best = m;
    }
  }
  r.all_best = metrics(s, truth, r.best_shift_s, false, max_gap);
  return r;
}

Headline headline(const Score& s) {
  return {s.accepted_best, s.accepted_zero.mse, s.best_shift_s, s.total, s.rejected};
}

}  // namespace rig::analysis
