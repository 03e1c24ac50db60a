#include "rig/analysis/point_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "rig/analysis/filter.hpp"
#include "rig/analysis/recording_context.hpp"
#include "rig/analysis/series.hpp"

namespace rig::analysis {
namespace {

constexpr double kNpix = 35, kThetaPix = 0.71674, kDeg2Rad = 3.14159265358979323846 / 180;
constexpr double kCountsPerPx = 10;  // PMW3901 motion counts are 1/10 pixel (BatDeck paper, §V)

Series telemetry_series(const PointRecording& r, const timesync::ClockFit& fit, const std::string& name,
                        double scale = 1) {
  std::vector<double> t, v;
  for (const auto& s : r.telemetry) {
    for (const auto& [n, x] : s.values) {
      if (n != name) continue;
      const double th = fit.to_host(s.t_drone_s);
      if (!t.empty() && th <= t.back()) continue;
      t.push_back(th);
      v.push_back(x * scale);
    }
  }
  return Series(t, v);
}

// Grades the headline (the figure every report shows) against the sweep's limits for `method`.
MethodResult grade(const Score& sc, const sweep::Sweep& sw, const std::string& method) {
  MethodResult m;
  m.score = sc;
  auto it = sw.limits.find(method);
  if (it == sw.limits.end()) return m;
  m.graded = true;
  const Headline h = headline(sc);
  const Metrics& met = h.best;
  auto worst = [](sweep::Verdict a, sweep::Verdict b) { return static_cast<int>(a) > static_cast<int>(b) ? a : b; };
  const auto& L = it->second;
  if (L.mse) m.verdict = worst(m.verdict, sweep::grade(met.mse, *L.mse));
  if (L.abs_bias) m.verdict = worst(m.verdict, sweep::grade(std::abs(met.bias), *L.abs_bias));
  if (L.std) m.verdict = worst(m.verdict, sweep::grade(met.std, *L.std));
  if (L.rejection_rate && h.total > 0)
    m.verdict = worst(m.verdict, sweep::grade(h.rejection_rate(), *L.rejection_rate));
  return m;
}

// Ground truth: mocap x on the host clock, centred difference over ±2 frames.
Series truth_from_mocap(const PointRecording& r, const timesync::ClockFit& mocap, PointAnalysis& a) {
  std::vector<double> tx, x;
  for (const auto& m : r.mocap) {
    if (!m.tracked) continue;
    const double th = mocap.to_host(m.t_exposure_s);
    if (!tx.empty() && th <= tx.back()) continue;
    tx.push_back(th);
    x.push_back(m.pos[0]);
  }
  std::vector<double> tv, v;
  for (std::size_t i = 2; i + 2 < tx.size(); ++i) {
    const double dt = tx[i + 2] - tx[i - 2];
    if (dt <= 0 || dt > 0.2) continue;  // across a dropout: no truth there
    tv.push_back(tx[i]);
    v.push_back((x[i + 2] - x[i - 2]) / dt);
  }
  for (std::size_t i = 0; i < tv.size(); ++i) a.series["truth"].push_back({tv[i], v[i]});
  return Series(tv, v);
}

EstimatorConfig estimator_config(const PointRecording& r, const sweep::Sweep& sw, const sweep::Bench& bench) {
  EstimatorConfig ec;
  ec.sensor_a = bench.kit.sensor_a;
  ec.sensor_b = bench.kit.sensor_b;
  ec.baseline_m = bench.kit.baseline_m;
  ec.phase_sign = bench.kit.phase_sign;
  ec.temperature_c = r.temperature_c;
  ec.humidity_pct = r.humidity_pct;
  ec.interleave = sw.pulses.interleave;
  ec.min_coherence = sw.min_coherence;
  ec.max_speed_mps = sw.max_speed_mps;
  ec.echo.min_height_m = std::max(0.05, r.height_m - 0.25);
  ec.echo.max_height_m = r.height_m + 0.25;
  return ec;
}

// Both ultrasonic methods from the same records, then the filter; estimate times on the host clock.
void ultrasonic(const PointRecording& r, const sweep::Sweep& sw, const sweep::Bench& bench,
                const AppliedCalibration* cal, PointAnalysis& a) {
  if (r.pulses.empty()) return;
  EstimatorConfig ec = estimator_config(r, sw, bench);
  if (cal) {
    ec.phi0_batrig_rad = cal->phi0_batrig_rad;
    ec.phi0_paper_rad = cal->phi0_paper_rad;
    if (cal->phase_sign) ec.phase_sign = *cal->phase_sign;
    if (cal->baseline_m) ec.baseline_m = *cal->baseline_m;
    a.calibration = *cal;
  }
  const double kit_t0 = static_cast<double>(r.pulses.front().time_us) * 1e-6;
  const double g = r.kit_ready_s;
  const auto fit = a.kit;
  auto kit_to_host = [fit, g](double t) { return fit.to_host(t + g) - g; };
  // The at-rest segment, on the kit's clock: zero-velocity calibration.
  ec.calib_static_s = std::max(0.2, (r.host_static_end + g - a.kit.offset_s) / (1 + a.kit.drift) - g - kit_t0 - 0.1);
  const Series gyro = telemetry_series(r, a.drone, "gyro.y", kDeg2Rad);
  const Series acc = telemetry_series(r, a.drone, "acc.x", 9.81);
  VelocityEstimator est(ec, r.header);
  est.set_gyro([&gyro, kit_to_host](double t) { return gyro.at(kit_to_host(t), 0.1); });
  for (const auto& p : r.pulses) {
    protocols::RsRecord rec = p.record;
    rec.time_s = static_cast<double>(p.time_us) * 1e-6;  // exact kit time
    est.push(rec, a.estimates);
  }
  est.finish(a.estimates);
  a.phi0_batrig = est.phi0_batrig();
  a.phi0_paper = est.phi0_paper();
  for (auto& e : a.estimates) e.t_s = kit_to_host(e.t_s);
  FilterConfig fc;
  fc.dv_dphi = est.speed_of_sound() * est.speed_of_sound() / (4 * 3.14159265358979 * ec.baseline_m * est.carrier_hz());
  apply_filter(a.estimates, fc, acc.empty() ? nullptr : &acc);
}

void score_ultrasonic(const Series& truth, const sweep::Sweep& sw, PointAnalysis& a) {
  std::vector<Sample> paper, batrig, raw;
  for (const auto& e : a.estimates) {
    const auto t = truth.at(e.t_s, 0.1);
    a.truth_at_estimate.push_back(t ? *t : NAN);
    if (e.reject == Reject::kCalibrating) continue;
    paper.push_back({e.t_s, e.v_paper, e.paper_accepted()});
    raw.push_back({e.t_s, e.v_raw, e.accepted()});
    // Filtered batrig counts where the pair underneath was accepted (the filter also bridges
    // rejected pairs; headline() scores accepted estimates only, the same rule as every method),
    // so its rejection rate is that of the pairs and a limit on it means something.
    batrig.push_back({e.t_s, e.v, std::isfinite(e.v) && e.accepted()});
  }
  a.methods["paper"] = grade(score(paper, truth), sw, "paper");
  a.methods["batrig_raw"] = grade(score(raw, truth), sw, "batrig_raw");
  a.methods["batrig"] = grade(score(batrig, truth), sw, "batrig");
}

// Optical flow (PMW3901 counts per 10 ms log period, scaled by the ToF height) and onboard.
void flow_and_onboard(const PointRecording& r, const Series& truth, const sweep::Sweep& sw, PointAnalysis& a) {
  std::vector<Sample> flow, onboard;
  for (const auto& s : r.telemetry) {
    double dx = NAN, zr = NAN, w = 0, vx = NAN;
    for (const auto& [n, val] : s.values) {
      if (n == "motion.deltaX") dx = val;
      if (n == "range.zrange") zr = val / 1000;
      if (n == "gyro.y") w = val * kDeg2Rad;
      if (n == "stateEstimate.vx") vx = val;
    }
    const double th = a.drone.to_host(s.t_drone_s);
    if (std::isfinite(dx) && std::isfinite(zr) && zr > 0.02)
      flow.push_back({th, (dx / (0.01 * kCountsPerPx * kNpix / kThetaPix) + w) * zr, true});
    if (std::isfinite(vx)) onboard.push_back({th, vx, true});
  }
  for (const auto& s : flow) a.series["flow"].push_back({s.t, s.v});
  for (const auto& s : onboard) a.series["onboard"].push_back({s.t, s.v});
  a.methods["flow"] = grade(score(flow, truth), sw, "flow");
  a.methods["onboard"] = grade(score(onboard, truth), sw, "onboard");
}

}  // namespace

nlohmann::json AppliedCalibration::to_json() const {
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); };
  return {
      {"id", id},
      {"paper", {{"phi0_paper_rad", opt(phi0_paper_rad)}}},
      {"batrig",
       {{"phi0_batrig_rad", opt(phi0_batrig_rad)}, {"phase_sign", opt(phase_sign)}, {"baseline_m", opt(baseline_m)}}}};
}

PointAnalysis analyse(const PointRecording& r, const sweep::Sweep& sw, const sweep::Bench& bench,
                      const AppliedCalibration* calibration) {
  PointAnalysis a;
  a.kit = r.kit_clock;
  a.mocap = r.mocap_clock;
  a.drone = r.drone_clock;
  a.host = r.host;
  a.recording = recording_context(r, bench.kit);
  for (auto [name, f] :
       {std::pair{"evalkit", &a.kit}, std::pair{"natnet", &a.mocap}, std::pair{"crazyflie", &a.drone}}) {
    if (!f->poor) continue;
    char why[160];
    std::snprintf(why, sizeof why, "alignment poor: %s residual %.1f ms RMS over %zu of %zu samples, drift %.0f ppm",
                  name, f->residual_rms_s * 1e3, f->used, f->n, f->drift * 1e6);
    a.invalid.emplace_back(why);
  }
  // The simulator's own lateness (docs/architecture.md §3.1): its samples no longer describe the
  // instants they are stamped with.
  if (r.host.sim_behind > 0) {
    a.invalid.push_back("simulator fell behind: " + std::to_string(r.host.sim_behind) + " samples sent more than " +
                        std::to_string(std::lround(r.host.sim_behind_limit_ms)) + " ms late during the point");
  }
  if (r.host.sim_status_unknown)
    a.invalid.emplace_back("simulator status unavailable: rig-sim did not report whether it kept real time");
  const Series truth = truth_from_mocap(r, a.mocap, a);
  ultrasonic(r, sw, bench, calibration, a);
  score_ultrasonic(truth, sw, a);
  flow_and_onboard(r, truth, sw, a);
  for (const auto& [name, m] : a.methods) {
    if (m.graded && static_cast<int>(m.verdict) > static_cast<int>(a.verdict)) a.verdict = m.verdict;
  }
  return a;
}

}  // namespace rig::analysis
