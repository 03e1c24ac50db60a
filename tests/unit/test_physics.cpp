// Geometry and closed forms (docs/physics.md §1): exact Δm against 2aβ/(1−β²), independence of height
// and gap, the paper formula's asymmetry and missing roots, pitch-rate sign, air properties.
#include <catch2/catch.hpp>

#include <cmath>

#include "rig/analysis/velocity_formulas.hpp"
#include "sim/acoustics/air.hpp"
#include "sim/acoustics/kinematics.hpp"
#include "test_motion.hpp"

using namespace rig;
using rig::test::LinearMotion;

namespace {
constexpr double kA = 0.038, kC = 343.2;
const sim::Vec3 kOffA{-kA / 2, 0, 0}, kOffB{kA / 2, 0, 0};

// Δm from exact event solving: A→B received at t_r, B→A received gap later.
double exact_kinematic_dm(double h, double v, double gap, double vz = 0) {
  LinearMotion m({0, 0, h}, {v, 0, vz});
  const double t_r = 0.01;
  return sim::specular_path(m, kOffA, kOffB, t_r, kC) - sim::specular_path(m, kOffB, kOffA, t_r + gap, kC);
}
}  // namespace

TEST_CASE("exact kinematics reproduce dm = 2a*beta/(1-beta^2) at every height") {
  for (double h : {0.2, 0.56, 1.0, 1.5}) {
    for (double v : {-2.0, -0.5, 0.0, 0.3, 1.5, 2.0}) {
      INFO("h " << h << " v " << v);
      CHECK(exact_kinematic_dm(h, v, 0.0) == Approx(analysis::exact_delta_m(kA, v / kC)).margin(1e-10));
    }
  }
}

TEST_CASE("dm does not depend on the gap T between the two records") {
  const double ref = exact_kinematic_dm(0.56, 1.5, 0.0);
  for (double gap : {0.003, 0.010, 0.050}) CHECK(exact_kinematic_dm(0.56, 1.5, gap) == Approx(ref).margin(1e-10));
  // The exact inverse returns the velocity.
  CHECK(analysis::velocity_exact(ref, kA, kC) == Approx(1.5).epsilon(1e-9));
  // The linear formula is off by beta^2 only.
  CHECK(analysis::velocity_linear(ref, kA, kC) / 1.5 - 1 == Approx(std::pow(1.5 / kC, 2)).epsilon(0.01));
}

TEST_CASE("vertical motion enters sequential pairs as -c*vz*T/a") {
  const double gap = 0.00377;
  const double dm = exact_kinematic_dm(0.56, 0.0, gap, 0.005);
  const double v_app = analysis::velocity_linear(dm, kA, kC);
  CHECK(v_app == Approx(-kC * 0.005 * gap / kA).epsilon(0.05));  // about -0.17 m/s from 5 mm/s
}

TEST_CASE("the paper's quadratic formula is biased and not odd in v") {
  const double h = 0.56;
  auto paper = [&](double v) {
    LinearMotion m({0, 0, h}, {v, 0, 0});
    const double t1 = sim::specular_path(m, kOffA, kOffB, 0.01, kC) / kC;
    return analysis::velocity_paper(analysis::exact_delta_m(kA, v / kC), t1, kA, kC);
  };
  // docs/physics.md §1.3 table: 1.740 / -2.566 at 0.56 m.
  CHECK(*paper(2.0) == Approx(1.740).margin(0.005));
  CHECK(*paper(-2.0) == Approx(-2.566).margin(0.005));
  CHECK(*paper(0.5) == Approx(0.480).margin(0.002));
  CHECK(*paper(-0.5) == Approx(-0.524).margin(0.002));
  // Swapping A and B flips v; the formula does not follow.
  CHECK(std::abs(*paper(1.0) + *paper(-1.0)) > 0.05);
  // No real root below -a/(4*t1) ~ -1.6 m/s at 1 m.
  LinearMotion m1({0, 0, 1.0}, {-2.0, 0, 0});
  const double t1 = sim::specular_path(m1, kOffA, kOffB, 0.01, kC) / kC;
  CHECK_FALSE(analysis::velocity_paper(analysis::exact_delta_m(kA, -2.0 / kC), t1, kA, kC).has_value());
}

TEST_CASE("pitch rate appears as v = -omega*h (so compensation is v += omega*h)") {
  const double h_com = 0.56, d = 0.015;
  for (double w : {0.5, 2.0}) {
    LinearMotion m({0, 0, h_com}, {0, 0, 0}, w);
    const sim::Vec3 a{-kA / 2, 0, -d}, b{kA / 2, 0, -d};
    // Centre the pair of receptions on t = 0, where the pitch is zero.
    const double tau = 2 * (h_com - d) / kC;
    const double dm = sim::specular_path(m, a, b, -0.5 * tau, kC) - sim::specular_path(m, b, a, 0.5 * tau, kC);
    INFO("omega " << w);
    CHECK(analysis::velocity_exact(dm, kA, kC) == Approx(-w * h_com).epsilon(0.01));
  }
}

TEST_CASE("wrap velocity is c^2/(4af)") {
  CHECK(analysis::wrap_velocity(kA, 343.0, 175e3) == Approx(4.42).margin(0.01));
  CHECK(analysis::wrap_velocity(kA, 346.0, 175e3) == Approx(4.50).margin(0.01));
}

TEST_CASE("air: speed of sound and absorption at 175 kHz") {
  CHECK(sim::speed_of_sound({20.0, 0.0, 101.325}) == Approx(343.2).margin(0.1));
  const double wet = sim::speed_of_sound({20.0, 50.0, 101.325}) - sim::speed_of_sound({20.0, 0.0, 101.325});
  CHECK(wet == Approx(0.63).margin(0.05));
  const double per_k = sim::speed_of_sound({21.0, 0.0, 101.325}) - sim::speed_of_sound({20.0, 0.0, 101.325});
  CHECK(per_k == Approx(0.60).margin(0.03));
  CHECK(sim::absorption_db_per_m(175e3, {20.0, 50.0, 101.325}) == Approx(6.7).margin(0.4));
  // The estimator's simpler model agrees with the simulator's within 0.1 m/s at room conditions.
  CHECK(analysis::speed_of_sound_estimate(20, 50) == Approx(sim::speed_of_sound({20, 50, 101.325})).margin(0.1));
}
