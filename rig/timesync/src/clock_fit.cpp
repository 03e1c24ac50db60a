#include "rig/timesync/clock_fit.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace rig::timesync {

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
  // Lower convex hull (monotone chain).
  std::vector<std::pair<double, double>> hull;
  auto cross = [](auto& o, auto& a, auto& b) {
    return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
  };
  for (const auto& q : p) {
    while (hull.size() >= 2 && cross(hull[hull.size() - 2], hull.back(), q) <= 0) hull.pop_back();
    hull.push_back(q);
  }
  // The supporting line minimising Σ residuals is the hull edge whose slope is closest to
  // balancing the points on either side (the LP optimum lies on an edge): check each edge.
  double best = INFINITY, slope = 0, icpt = hull.front().second;
  const double sum_d = std::accumulate(p.begin(), p.end(), 0.0, [](double s, auto& q) { return s + q.first; });
  const double sum_h = std::accumulate(p.begin(), p.end(), 0.0, [](double s, auto& q) { return s + q.second; });
  for (std::size_t k = 0; k + 1 < hull.size(); ++k) {
    const double dx = hull[k + 1].first - hull[k].first;
    if (dx <= 0) continue;
    const double m = (hull[k + 1].second - hull[k].second) / dx;
    const double b = hull[k].second - m * hull[k].first;
    const double total = sum_h - m * sum_d - b * static_cast<double>(n);  // Σ residuals (all ≥ 0)
    if (total < best) {
      best = total;
      slope = m;
      icpt = b;
    }
  }
  f.drift = slope - 1;
  f.offset_s = h0 + icpt - slope * d0;
  double ss = 0;
  for (const auto& q : p) {
    const double r = q.second - (icpt + slope * q.first);
    ss += r * r;
    f.residual_max_s = std::max(f.residual_max_s, r);
  }
  f.residual_rms_s = std::sqrt(ss / static_cast<double>(n));
  f.poor = n < opt.min_samples || f.residual_rms_s > opt.max_residual_rms_s;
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
