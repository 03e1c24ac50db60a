// Velocity estimator on synthetic IQ: tight recovery on noiseless data, noise-derived bounds on
// noisy data, wrap range, gyro compensation, interleaving, echo gating, bad configuration.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "rig/analysis/estimator.hpp"
#include "rig/analysis/velocity_formulas.hpp"
#include "sim/acoustics/iq_model.hpp"
#include "synth_records.hpp"
#include "test_motion.hpp"

using namespace rig;
using rig::test::LinearMotion;

namespace {

const sim::Surface kTable{"table", 0.995, 0.0, -200, 4e4, 0.3, 1.0, 0.05};

std::vector<analysis::Estimate> run(analysis::VelocityEstimator& est, const std::vector<protocols::RsRecord>& recs) {
  std::vector<analysis::Estimate> out;
  for (const auto& r : recs) est.push(r, out);
  est.finish(out);
  return out;
}

struct Calibrated {
  double phi0_b, phi0_p;
};

// Zero-velocity calibration on a static recording with the same devices.
Calibrated calibrate(sim::IqModel& m, double h, const sim::PulseConditions& cond, analysis::EstimatorConfig cfg,
                     int odr = 2) {
  LinearMotion still({0, 0, h}, {0, 0, 0});
  cfg.calib_static_s = 10.0;
  analysis::VelocityEstimator est(cfg, test::header_for(m, 340, odr));
  run(est, test::synth_records(m, still, cond, 0.0, 60, 4.886e-3 * odr / 2, odr));
  return {*est.phi0_batrig(), *est.phi0_paper()};
}

analysis::EstimatorConfig fixed(analysis::EstimatorConfig cfg, const Calibrated& c) {
  cfg.calib_static_s = 0;
  cfg.phi0_batrig_rad = c.phi0_b;
  cfg.phi0_paper_rad = c.phi0_p;
  return cfg;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

}  // namespace

TEST_CASE("noiseless records give the velocity to 1 mm per s with both inversions") {
  // PMUTs tuned to f_op: a detuned resonator's envelope phase slope adds a real scale error of
  // about Δf_n/f (0.1 %), which a velocity-scale calibration on the stand would remove.
  sim::AcousticParams p = test::quiet_params();
  p.fn_spread_hz = 0;
  sim::IqModel m(p, test::pair_sensors(), kTable, 5);
  sim::PulseConditions cond;
  cond.air = {20, 50, 101.325};
  analysis::EstimatorConfig cfg;
  cfg.temperature_c = 20;
  cfg.humidity_pct = 50;
  const auto cal = calibrate(m, 0.56, cond, cfg);
  for (bool exact : {true, false}) {
    for (double v : {-1.8, -0.5, 0.0, 0.3, 1.2, 2.0}) {
      LinearMotion mo({0, 0, 0.56}, {v, 0, 0});
      auto c = fixed(cfg, cal);
      c.exact_inversion = exact;
      c.max_speed_mps = 3;
      analysis::VelocityEstimator est(c, test::header_for(m, 340, 2));
      const auto e = run(est, test::synth_records(m, mo, cond, 1.0, 20));  // last B→A: no A→B after it
      REQUIRE(e.size() == 10);
      for (const auto& x : e) {
        INFO("v " << v << " exact " << exact);
        CHECK(x.accepted());
        CHECK(x.interleaved == (&x != &e.back()));
        CHECK(x.v_raw == Approx(v).margin(1e-3));
        CHECK(x.coherence > 0.999);
        CHECK(x.height_m == Approx(0.56).margin(0.01));
      }
    }
  }
}

TEST_CASE("on noisy records the spread matches the noise-derived prediction") {
  const double sigma = 100.0, v = 0.5, h = 0.56;
  sim::IqModel quiet(test::quiet_params(), test::pair_sensors(), kTable, 9);
  sim::AcousticParams np = test::quiet_params();
  np.thermal_noise_lsb = sigma;
  sim::IqModel noisy(np, test::pair_sensors(), kTable, 9);
  sim::PulseConditions cond;
  analysis::EstimatorConfig cfg;
  cfg.interleave = false;
  const auto cal = calibrate(quiet, h, cond, cfg);
  LinearMotion mo({0, 0, h}, {v, 0, 0});
  // Predicted σ_v = dv/dφ·sqrt(2σ²/Σ_W|s|²) from the noiseless twin's echo window.
  const auto clean = test::synth_records(quiet, mo, cond, 1.0, 2);
  std::vector<analysis::cf> za, zb;
  analysis::decode_iq(clean[0].iq, za);
  analysis::decode_iq(clean[1].iq, zb);
  std::vector<float> scratch;
  analysis::VelocityEstimator probe(fixed(cfg, cal), test::header_for(quiet, 340, 2));
  const auto w = analysis::find_echo(za, zb, probe.sample_rate_hz(), probe.speed_of_sound(), cfg.echo, scratch);
  REQUIRE(w.found);
  double energy = 0;
  for (int k = w.k_lo; k <= w.k_hi; ++k) energy += std::norm(za[static_cast<std::size_t>(k)]);
  const double c = probe.speed_of_sound(), f = probe.carrier_hz();
  const double predicted = c * c / (4 * std::numbers::pi * cfg.baseline_m * f) * std::sqrt(2 * sigma * sigma / energy);

  analysis::VelocityEstimator est(fixed(cfg, cal), test::header_for(noisy, 340, 2));
  const auto e = run(est, test::synth_records(noisy, mo, cond, 1.0, 800));
  std::vector<double> vs;
  for (const auto& x : e)
    if (x.accepted()) vs.push_back(x.v_raw);
  REQUIRE(vs.size() > 380);
  const double mu = mean(vs);
  double ss = 0;
  for (double x : vs) ss += (x - mu) * (x - mu);
  const double sd = std::sqrt(ss / static_cast<double>(vs.size() - 1));
  INFO("predicted " << predicted << " measured " << sd << " from " << vs.size());
  CHECK(sd / predicted > 0.8);
  CHECK(sd / predicted < 1.25);
  CHECK(mu == Approx(v).margin(4 * sd / std::sqrt(static_cast<double>(vs.size()))));
}

TEST_CASE("velocities beyond c^2/(4af) wrap around") {
  sim::IqModel m(test::quiet_params(), test::pair_sensors(), kTable, 2);
  sim::PulseConditions cond;
  analysis::EstimatorConfig cfg;
  const auto cal = calibrate(m, 0.4, cond, cfg);
  auto c = fixed(cfg, cal);
  c.max_speed_mps = 10;
  c.exact_inversion = false;
  analysis::VelocityEstimator est(c, test::header_for(m, 340, 2));
  const double vw = analysis::wrap_velocity(c.baseline_m, est.speed_of_sound(), est.carrier_hz());
  for (double v : {vw - 0.3, vw + 0.3}) {
    LinearMotion mo({0, 0, 0.4}, {v, 0, 0});
    analysis::VelocityEstimator e2(c, test::header_for(m, 340, 2));
    const auto e = run(e2, test::synth_records(m, mo, cond, 1.0, 9));
    const double expect = v < vw ? v : v - 2 * vw;
    INFO("v " << v << " wrap " << vw);
    CHECK(e[0].v_raw == Approx(expect).margin(0.02));
  }
}

TEST_CASE("gyro compensation removes the pitch-rate term") {
  const double h = 0.56, w = 0.5, below = 0.015;
  sim::IqModel m(test::quiet_params(), test::pair_sensors(0.038, below), kTable, 4);
  sim::PulseConditions cond;
  analysis::EstimatorConfig cfg;
  cfg.com_above_sensors_m = below;
  const auto cal = calibrate(m, h - below, cond, cfg);
  LinearMotion mo({0, 0, h}, {0, 0, 0}, w);
  auto run_with = [&](bool gyro) {
    analysis::VelocityEstimator est(fixed(cfg, cal), test::header_for(m, 340, 2));
    if (gyro) est.set_gyro([w](double) { return std::optional<double>(w); });
    return run(est, test::synth_records(m, mo, cond, -0.01, 5));
  };
  CHECK(run_with(false)[0].v_raw == Approx(-w * h).margin(0.02));
  CHECK(run_with(true)[0].v_raw == Approx(0.0).margin(0.01));
}

TEST_CASE("interleaving cancels a vertical drift that biases sequential pairs") {
  const double h = 0.56, vz = 0.005, v = 0.5;
  sim::IqModel m(test::quiet_params(), test::pair_sensors(), kTable, 6);
  sim::PulseConditions cond;
  analysis::EstimatorConfig cfg;
  const auto cal = calibrate(m, h, cond, cfg);
  LinearMotion mo({0, 0, h}, {v, 0, vz});
  for (bool inter : {false, true}) {
    auto c = fixed(cfg, cal);
    c.interleave = inter;
    analysis::VelocityEstimator est(c, test::header_for(m, 340, 2));
    const auto e = run(est, test::synth_records(m, mo, cond, 0.1, 9));
    const double err = e[1].v_raw - v;
    INFO("interleave " << inter << " error " << err);
    if (inter) {
      CHECK(std::abs(err) < 0.005);
    } else {
      CHECK(err == Approx(-est.speed_of_sound() * vz * 4.886e-3 / 0.038).epsilon(0.1));
    }
  }
}

TEST_CASE("echo search skips ringdown and crosstalk at every usable ODR and height") {
  struct Case {
    double h;
    int odr;
  };
  for (Case k : {Case{0.25, 2}, Case{0.56, 2}, Case{1.0, 4}, Case{2.0, 8}}) {
    sim::IqModel m(test::quiet_params(), test::pair_sensors(), kTable, 8);
    sim::PulseConditions cond;
    LinearMotion still({0, 0, k.h}, {0, 0, 0});
    analysis::EstimatorConfig cfg;
    cfg.calib_static_s = 0;
    analysis::VelocityEstimator est(cfg, test::header_for(m, 340, k.odr));
    CHECK(est.sample_rate_hz() == Approx(175000.0 / k.odr));  // ODR read from the range labels
    const auto e = run(est, test::synth_records(m, still, cond, 0.0, 3, 0.02, k.odr));
    INFO("h " << k.h << " odr " << k.odr);
    REQUIRE(!e.empty());
    CHECK(e[0].reject != analysis::Reject::kNoEcho);
    CHECK(e[0].height_m == Approx(k.h).margin(0.02 * k.odr));
  }
}

TEST_CASE("unknown sensor ids and bad configuration are refused with a reason") {
  sim::IqModel m(test::quiet_params(), test::pair_sensors(), kTable, 1);
  analysis::EstimatorConfig cfg;
  cfg.sensor_b = 2;
  CHECK_THROWS_WITH(analysis::VelocityEstimator(cfg, test::header_for(m, 340, 2)),
                    Catch::Contains("sensor id 2 is not in the log header (it lists sensors 0, 1)"));
  cfg.sensor_b = 0;
  CHECK_THROWS_WITH(analysis::VelocityEstimator(cfg, test::header_for(m, 340, 2)), Catch::Contains("must differ"));
  analysis::EstimatorConfig ok;
  CHECK_THROWS_WITH(analysis::VelocityEstimator(ok, protocols::RsHeader{}), Catch::Contains("operating frequency"));
}

TEST_CASE("the IQ model is deterministic for a seed") {
  sim::AcousticParams p;
  p.thermal_noise_lsb = 50;
  LinearMotion mo({0, 0, 0.5}, {0.4, 0, 0});
  sim::PulseConditions cond;
  cond.turbulence.sigma_u_mps = 0.02;
  auto make = [&](uint64_t seed) {
    sim::IqModel m(p, test::pair_sensors(), kTable, seed);
    return test::synth_records(m, mo, cond, 0.0, 6);
  };
  CHECK(make(11) == make(11));
  CHECK_FALSE(make(11) == make(12));
}
