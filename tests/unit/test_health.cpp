// Rig health's comparison and state machine (docs/health.md): scatter alone never degrades, a
// consistent shift beyond the ratio does, with the interval from the cells' spread; lower-is-
// worse metrics turn round; the state goes good → degraded → quarantined and only a clearing
// (not a good night) ends a quarantine.
#include <catch2/catch.hpp>

#include "rig/health/judge.hpp"
#include "rig/health/state.hpp"

namespace {

using rig::health::Level;
using rig::health::Samples;

// Four cells (two surfaces × two heights) of one metric, one value each.
Samples cells(const std::string& metric, const std::string& subject, std::vector<double> v) {
  Samples s;
  const char* surfaces[] = {"table", "table", "carpet", "carpet"};
  const int heights[] = {400, 560, 400, 560};
  for (std::size_t i = 0; i < v.size(); ++i) s[{metric, subject, surfaces[i], heights[i]}] = {v[i]};
  return s;
}

const rig::health::MetricJudgement& only(const rig::health::Judgement& j) {
  REQUIRE(j.metrics.size() == 1);
  return j.metrics[0];
}

}  // namespace

TEST_CASE("scatter between cells does not degrade and a consistent shift does") {
  const Samples base = cells("mse", "batrig", {0.0010, 0.0008, 0.0020, 0.0015});
  // Each cell within ×0.6..×1.7: the interval straddles 1.
  auto j = rig::health::judge(cells("mse", "batrig", {0.0016, 0.0005, 0.0030, 0.0011}), base);
  CHECK(only(j).level == Level::kOk);
  CHECK(only(j).lo < 1);
  CHECK(only(j).hi > 1);
  CHECK(j.level == Level::kOk);
  CHECK(j.moved.empty());
  // Every cell ×3 (± a little): degraded, the interval above 2, named in "moved".
  j = rig::health::judge(cells("mse", "batrig", {0.0031, 0.0023, 0.0062, 0.0044}), base);
  CHECK(only(j).ratio == Approx(3).epsilon(0.05));
  CHECK(only(j).lo > 2);
  CHECK(only(j).level == Level::kDegraded);
  REQUIRE(j.moved.size() == 1);
  CHECK_THAT(j.moved[0], Catch::StartsWith("mse batrig x3"));
  // ×3 in two cells, ×1 in two: the same mean ratio is not enough when the cells disagree.
  j = rig::health::judge(cells("mse", "batrig", {0.0052, 0.0041, 0.0020, 0.0015}), base);
  CHECK(only(j).level == Level::kOk);
  // ×10 everywhere: quarantine.
  j = rig::health::judge(cells("mse", "batrig", {0.010, 0.008, 0.020, 0.015}), base);
  CHECK(j.level == Level::kQuarantine);
}

TEST_CASE("floors keep near-zero figures from counting as a doubling and lower-is-worse metrics turn round") {
  // |bias| 2 mm/s → 4 mm/s: both below the 1 cm/s floor, no change.
  auto j = rig::health::judge(cells("abs_bias", "batrig", {0.004, 0.004, 0.004, 0.004}),
                              cells("abs_bias", "batrig", {0.002, 0.002, 0.002, 0.002}));
  CHECK(only(j).ratio == Approx(1));
  CHECK(j.level == Level::kOk);
  // Pair rate halved: worse (ratio 2 in the worse direction), beyond ÷1.25.
  j = rig::health::judge(cells("pair_rate", "kit", {50, 52, 49, 51}), cells("pair_rate", "kit", {100, 104, 98, 102}));
  CHECK(only(j).ratio == Approx(2).epsilon(0.01));
  CHECK(j.level != Level::kOk);
  // Clock-fit residuals moved by a busy host: reported, never judged.
  j = rig::health::judge(cells("residual_rms_s", "crazyflie", {0.01, 0.01, 0.01, 0.01}),
                         cells("residual_rms_s", "crazyflie", {0.001, 0.001, 0.001, 0.001}));
  CHECK(only(j).level == Level::kQuarantine);
  CHECK_FALSE(only(j).judged);
  CHECK(j.level == Level::kOk);
}

TEST_CASE("a single cell takes its interval from its repeats") {
  Samples base, wide, tight;
  base[{"std", "batrig", "table", 400}] = {0.020, 0.021, 0.019, 0.020};
  tight[{"std", "batrig", "table", 400}] = {0.040, 0.041, 0.039, 0.040};
  wide[{"std", "batrig", "table", 400}] = {0.010, 0.080, 0.015, 0.055};
  CHECK(rig::health::judge(tight, base).level == Level::kDegraded);
  CHECK(rig::health::judge(wide, base).level == Level::kOk);  // the same mean, too scattered to say
  // Cells the runs do not share are not compared.
  Samples other;
  other[{"std", "batrig", "carpet", 400}] = {0.5};
  CHECK(rig::health::judge(other, base).metrics.empty());
}

TEST_CASE("health goes good to degraded to quarantined and only a clearing ends a quarantine") {
  using rig::health::next_state;
  rig::health::Judgement ok, degraded, quarantine;
  degraded.level = Level::kDegraded;
  degraded.moved = {"abs_bias batrig x3"};
  quarantine.level = Level::kQuarantine;
  quarantine.moved = {"abs_bias batrig x9"};
  rig::health::HealthState s;
  s = next_state(s, degraded, "t1");
  CHECK(s.state == "degraded");
  CHECK(s.since == "t1");
  CHECK_THAT(s.why, Catch::Contains("abs_bias batrig x3"));
  s = next_state(s, ok, "t2");
  CHECK(s.state == "good");  // a good night brings a degraded rig back
  s = next_state(s, degraded, "t3");
  s = next_state(s, degraded, "t4");
  CHECK(s.state == "quarantined");  // degraded twice in a row
  CHECK(s.since == "t4");
  CHECK_THAT(s.why, Catch::Contains("2 judged runs in a row"));
  s = next_state(s, ok, "t5");
  CHECK(s.state == "quarantined");  // stays until a technician clears it
  CHECK(s.since == "t4");
  rig::health::HealthState fresh;
  CHECK(next_state(fresh, quarantine, "t6").state == "quarantined");
}
