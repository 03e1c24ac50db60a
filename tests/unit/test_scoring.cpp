// Scoring: interpolation, metrics against hand-computed values, residual shift search,
// filters (median-3 removes an isolated outlier; Kalman gates it).
#include <catch2/catch.hpp>

#include <cmath>

#include "rig/analysis/filter.hpp"
#include "rig/analysis/scoring.hpp"

using namespace rig::analysis;

namespace {
Series sine_truth(double f = 0.5) {
  std::vector<double> t, v;
  for (int k = 0; k <= 20000; ++k) {
    t.push_back(k * 1e-3);
    v.push_back(std::sin(2 * M_PI * f * k * 1e-3));
  }
  return Series(t, v);
}
}  // namespace

TEST_CASE("series interpolation with gaps and integrals") {
  Series s({0, 1, 2, 10}, {0, 2, 4, 4});
  CHECK(*s.at(0.5) == Approx(1.0));
  CHECK_FALSE(s.at(-0.1).has_value());
  CHECK_FALSE(s.at(5.0, 1.0).has_value());  // inside a gap longer than allowed
  CHECK(*s.integral(0, 2) == Approx(4.0));
  CHECK(*s.integral(0.5, 1.5) == Approx(2.0));
}

TEST_CASE("metrics MSE RMSE bias and std on known errors") {
  Series zero({0, 10}, {0, 0});
  CHECK(metrics({{1, 0.1, true}}, zero, 0, true).n == 0);  // 10 s truth gap: not interpolated
  std::vector<Sample> s{{1, 0.1, true}, {2, -0.1, true}, {3, 0.3, true}, {4, 5.0, false}};
  const Metrics acc = metrics(s, zero, 0, true, 100.0);
  CHECK(acc.n == 3);
  CHECK(acc.mse == Approx((0.01 + 0.01 + 0.09) / 3));
  CHECK(acc.rmse == Approx(std::sqrt(acc.mse)));
  CHECK(acc.bias == Approx(0.1));
  CHECK(acc.std == Approx(std::sqrt(acc.mse - 0.01)));
  const Metrics all = metrics(s, zero, 0, false, 100.0);
  CHECK(all.n == 4);
  CHECK(all.mse == Approx((0.11 + 25.0) / 4));
}

TEST_CASE("the residual time shift is found") {
  const Series truth = sine_truth();
  std::vector<Sample> s;
  for (int k = 100; k < 1900; ++k) {
    const double t = k * 0.01;
    s.push_back({t - 0.012, *truth.at(t), true});  // estimates stamped 12 ms early
  }
  const Score sc = score(s, truth);
  CHECK(sc.best_shift_s == Approx(0.012).margin(1e-9));
  CHECK(sc.accepted_best.mse < 1e-8);
  CHECK(sc.accepted_zero.mse > 1e-4);
}

TEST_CASE("median-3 and the Kalman gate remove an isolated outlier") {
  std::vector<Estimate> e;
  for (int k = 0; k < 200; ++k) {
    Estimate x;
    x.t_s = k * 0.01;
    x.coherence = 0.99;
    x.v_raw = 0.5 + (k == 100 ? 1.2 : 0.0);
    e.push_back(x);
  }
  FilterConfig med;
  med.median3 = true;
  med.kalman = false;
  auto a = e;
  apply_filter(a, med, nullptr);
  CHECK(a[100].v == Approx(0.5));
  FilterConfig kf;
  auto b = e;
  apply_filter(b, kf, nullptr);
  CHECK(b[100].reject == Reject::kInnovation);
  CHECK(b[150].v == Approx(0.5).margin(1e-3));
  // A genuine step is followed after max_consecutive_rejects, not locked out.
  auto c = e;
  for (int k = 120; k < 200; ++k) c[static_cast<std::size_t>(k)].v_raw = 1.5;
  apply_filter(c, kf, nullptr);
  CHECK(c[199].v == Approx(1.5).margin(0.01));
}
