// Reproduces the BatDeck paper's velocity table on the model: the table at 0.56 m and the carpet
// at 0.55 m, motors on, back and forth along X at up to 1 m/s (fixtures/scenarios/paper_*.json),
// the paper's method and batrig's on the same recordings, side by side with the paper's figures.
// Also the paper formula's bias at ±2 m/s at 0.56 m and 1.0 m.
// --check: exit 1 unless the paper method is within ±30 % of the paper and batrig meets its
// targets (MSE ≤ 0.005 table, ≤ 0.03 carpet). Deterministic per scenario seed.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>

#include "rig/analysis/pipeline.hpp"
#include "rig/analysis/velocity_formulas.hpp"
#include "sim/acoustics/air.hpp"
#include "sim/acoustics/kinematics.hpp"
#include "sim/acoustics/scenario.hpp"

using namespace rig;

namespace {

struct Row {
  double paper_ref;  // the paper's ultrasonic MSE
  double target;     // batrig target
  analysis::MethodScores s;
  sim::Scenario sc;
};

Row run(const std::string& file, double paper_ref, double target) {
  Row r{paper_ref, target, {}, sim::load_scenario(std::string(RIG_SOURCE_DIR) + "/fixtures/scenarios/" + file)};
  std::stringstream log, truth, imu;
  sim::generate_recording(r.sc, {&log, &truth, &imu});
  // Ground truth and IMU through the same CSV code rig-estimate uses.
  const auto tt = analysis::read_csv(truth, "truth"), it = analysis::read_csv(imu, "imu");
  const auto tr = analysis::series_from(tt, "truth", "t_s", "v_baseline_mps");
  const auto gy = analysis::series_from(it, "imu", "t_s", "gyro_y_rps");
  const auto ac = analysis::series_from(it, "imu", "t_s", "acc_x_mps2");
  analysis::PipelineOptions po;
  po.estimator.temperature_c = r.sc.air.temperature_c;
  po.estimator.humidity_pct = r.sc.air.humidity_pct;
  po.estimator.calib_static_s = r.sc.static_lead_s * 0.8;
  po.gyro_y = &gy;
  po.acc_x = &ac;
  log.seekg(0);
  const auto res = analysis::estimate_log(log, po);
  r.s = analysis::score_methods(res.estimates, tr);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  const bool check = argc > 1 && std::strcmp(argv[1], "--check") == 0;
  const Row table = run("paper_table.json", 0.019, 0.005);
  const Row carpet = run("paper_carpet.json", 0.119, 0.03);

  std::printf("BatDeck velocity table on the model (MSE in (m/s)^2, accepted estimates, best shift)\n\n");
  std::printf("  %-34s %12s %12s\n", "method", "table 0.56 m", "carpet 0.55 m");
  std::printf("  %-34s %12.3f %12.3f\n", "paper: ultrasonic (published)", table.paper_ref, carpet.paper_ref);
  std::printf("  %-34s %12.3f %12.3f\n", "paper: optical flow (published)", 0.112, 0.009);
  std::printf("  %-34s %12.3f %12.3f\n", "paper: EKF IMU+flow (published)", 0.082, 0.001);
  std::printf("  %-34s %12.4f %12.4f   (%+.0f %% / %+.0f %% vs published)\n", "model: paper method",
              table.s.paper.accepted_best.mse, carpet.s.paper.accepted_best.mse,
              100 * (table.s.paper.accepted_best.mse / table.paper_ref - 1),
              100 * (carpet.s.paper.accepted_best.mse / carpet.paper_ref - 1));
  std::printf("  %-34s %12.4f %12.4f\n", "model: batrig per pair", table.s.raw.accepted_best.mse,
              carpet.s.raw.accepted_best.mse);
  std::printf("  %-34s %12.5f %12.5f   (targets <= %.3f / %.3f)\n", "model: batrig filtered (all pairs)",
              table.s.filtered.all_best.mse, carpet.s.filtered.all_best.mse, table.target, carpet.target);
  std::printf("\n  paper method detail: rejected %zu / %zu (table), %zu / %zu (carpet); best shift %+.0f / %+.0f ms\n",
              table.s.paper.rejected, table.s.paper.total, carpet.s.paper.rejected, carpet.s.paper.total,
              table.s.paper.best_shift_s * 1e3, carpet.s.paper.best_shift_s * 1e3);
  std::printf("  batrig per pair: rejected %zu / %zu (table), %zu / %zu (carpet); MSE over all pairs %.4f / %.4f\n",
              table.s.raw.rejected, table.s.raw.total, carpet.s.raw.rejected, carpet.s.raw.total,
              table.s.raw.all_best.mse, carpet.s.raw.all_best.mse);
  const auto& a = table.sc.acoustics;
  const auto& f = table.sc.airflow;
  std::printf(
      "  calibrated model: motor noise %.0f LSB at hover thrust %.2f, sigma_u %.3f m/s, pitch-rate jitter %.2f rad/s,\n"
      "    v_z jitter %.1f mm/s, A_ref %.0f LSB at %.2f m, carpet sigma_h %.2f mm, diffuse %.0f dB\n",
      f.motor_noise_lsb_at_hover, f.hover_thrust, f.sigma_u_at_hover_mps, table.sc.platform.pitch_rate_rms_at_hover,
      table.sc.platform.vz_rms_at_hover_mps * 1e3, a.a_ref_lsb, a.l_ref_m, carpet.sc.surface.roughness_rms_m * 1e3,
      carpet.sc.surface.diffuse_level_db);

  std::printf("\nPaper quadratic formula fed with the exact path difference (c = 343.2 m/s)\n");
  std::printf("  %-8s %-8s %12s %12s %10s\n", "h [m]", "v [m/s]", "paper v", "exact v", "error");
  const double c = 343.2, aa = 0.038;
  for (double h : {0.56, 1.0}) {
    for (double v : {2.0, -2.0, 1.0, -1.0}) {
      const double beta = v / c;
      const double dm = analysis::exact_delta_m(aa, beta);
      const double l_ab = (aa * beta + std::sqrt(aa * aa + 4 * h * h * (1 - beta * beta))) / (1 - beta * beta);
      const auto vp = analysis::velocity_paper(dm, l_ab / c, aa, c);
      const double ve = analysis::velocity_exact(dm, aa, c);
      if (vp) {
        std::printf("  %-8.2f %+-8.1f %12.3f %12.3f %+9.1f %%\n", h, v, *vp, ve,
                    100 * (std::abs(*vp) / std::abs(v) - 1));
      } else {
        std::printf("  %-8.2f %+-8.1f %12s %12.3f %10s\n", h, v, "no root", ve, "-");
      }
    }
  }

  if (!check) return 0;
  bool ok = true;
  auto within = [&](const char* what, double got, double lo, double hi) {
    if (!(got >= lo && got <= hi)) {
      std::printf("CHECK FAILED: %s = %.5f outside [%.5f, %.5f]\n", what, got, lo, hi);
      ok = false;
    }
  };
  within("paper method, table", table.s.paper.accepted_best.mse, 0.7 * 0.019, 1.3 * 0.019);
  within("paper method, carpet", carpet.s.paper.accepted_best.mse, 0.7 * 0.119, 1.3 * 0.119);
  within("batrig, table", table.s.filtered.all_best.mse, 0, 0.005);
  within("batrig, carpet", carpet.s.filtered.all_best.mse, 0, 0.03);
  std::printf(ok ? "\ncalibration check: passed\n" : "\ncalibration check: FAILED\n");
  return ok ? 0 : 1;
}
