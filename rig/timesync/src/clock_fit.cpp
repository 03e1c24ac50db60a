#include "rig/timesync/clock_fit.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace rig::timesync {

namespace {

struct Line {
  double slope = 1, icpt = 0;  ///< h − h0 = icpt + slope·(d − d0)
};

// The supporting line of the lower convex hull of `p` (sorted by device time) that minimises the
// summed residuals: the LP optimum lies on a hull edge, so each edge is checked.
Line hull_fit(const std::vector<std::pair<double, double>>& p) {
  std::vector<std::pair<double, double>> hull;
  auto cross = [](auto& o, auto& a, auto& b) {
    return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
  };
  for (const auto& q : p) {
    while (hull.size() >= 2 && cross(hull[hull.size() - 2], hull.back(), q) <= 0) hull.pop_back();
    hull.push_back(q);
  }
  Line best_line{1, hull.front().second - hull.front().first};
  double best = INFINITY;
  const double sum_d = std::accumulate(p.begin(), p.end(), 0.0, [](double s, auto& q) { return s + q.first; });
  const double sum_h = std::accumulate(p.begin(), p.end(), 0.0, [](double s, auto& q) { return s + q.second; });
  for (std::size_t k = 0; k + 1 < hull.size(); ++k) {
    const double dx = hull[k + 1].first - hull[k].first;
    if (dx <= 0) continue;
    const double m = (hull[k + 1].second - hull[k].second) / dx;
    const double b = hull[k].second - m * hull[k].first;
    const double total = sum_h - m * sum_d - b * static_cast<double>(p.size());  // Σ residuals (all ≥ 0)
    if (total < best) {
      best = total;
      best_line = {m, b};
    }
  }
  return best_line;
}

double residual(const Line& l, const std::pair<double, double>& q) {
  return q.second - (l.icpt + l.slope * q.first);
}

}  // namespace

ClockFit fit_min_delay(const std::vector<double>& d, const std::vector<double>& h, const FitOptions& opt) {
  ClockFit f;
  const std::size_t n = std::min(d.size(), h.size());
  f.n = n;
  if (n < 2) return f;
  // Work relative to the first sample for conditioning.
  std::vector<std::size_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return d[a] < d[b]; });
  const double d0 = d[idx.front()], h0 = h[idx.front()];
  std::vector<std::pair<double, double>> p;
  p.reserve(n);
  for (auto i : idx) p.emplace_back(d[i] - d0, h[i] - h0);
  // Weighted by delay: refit on the samples within max(keep_within, median residual) of the first.
  const Line first = hull_fit(p);
  std::vector<double> r;
  for (const auto& q : p) r.push_back(residual(first, q));
  std::vector<double> sorted = r;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted.end());
  const double keep = std::max(opt.keep_within_s, sorted[n / 2]);
  std::vector<std::pair<double, double>> kept;
  for (std::size_t i = 0; i < n; ++i)
    if (r[i] <= keep) kept.push_back(p[i]);
  const Line line = kept.size() >= 2 && kept.size() < n ? hull_fit(kept) : first;
  f.drift = line.slope - 1;
  f.offset_s = h0 + line.icpt - line.slope * d0;
  f.used = kept.size();
  double ss = 0;
  for (const auto& q : kept) ss += residual(line, q) * residual(line, q);
  for (const auto& q : p) f.residual_max_s = std::max(f.residual_max_s, residual(line, q));
  f.residual_rms_s = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(1, kept.size())));
  f.poor = f.n < opt.min_samples || f.residual_rms_s > opt.max_residual_rms_s || std::abs(f.drift) > opt.max_drift;
  return f;
}

void ClockTracker::add(double d, double h) {
  const long k = static_cast<long>(std::floor(d / bucket_));
  auto it = min_.find(k);
  if (it == min_.end() || h - d < it->second.second - it->second.first) min_[k] = {d, h};
  const long oldest = k - static_cast<long>(window_ / bucket_);
  while (!min_.empty() && min_.begin()->first < oldest) min_.erase(min_.begin());
}

ClockFit ClockTracker::fit(const FitOptions& opt) const {
  std::vector<double> d, h;
  for (const auto& [k, v] : min_) {
    d.push_back(v.first);
    h.push_back(v.second);
  }
  FitOptions o = opt;
  o.min_samples = std::min<std::size_t>(opt.min_samples, 8);
  return fit_min_delay(d, h, o);
}

}  // namespace rig::timesync
