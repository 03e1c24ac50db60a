// rig-estimate: velocity from any Red Swallow log (a TDK eval-kit recording or rig-synth's),
// estimates as CSV, and with ground truth the metrics of both methods.
// Exit codes: 0 ok, 2 bad arguments or unusable input.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <string>

#include "rig/analysis/pipeline.hpp"

namespace {

using namespace rig::analysis;

const char* kUsage = R"(usage: rig-estimate LOG [options]

  --out FILE            write estimates as CSV (default: none)
  --truth FILE          ground-truth CSV: prints MSE/RMSE/bias/std for both methods
  --truth-time COL      time column in the truth CSV (default t_s)
  --truth-column COL    velocity column (default v_baseline_mps)
  --imu FILE            IMU CSV (t_s, gyro_y_rps, acc_x_mps2): gyro compensation and fusion
  --sensor-a ID --sensor-b ID   sensor ids of A and B (default 0 and 1)
  --baseline M          sensor spacing a (default 0.038)
  --temp C --humidity P air for the speed of sound (default 20 °C, 50 %)
  --odr N               ODR divider (default: from the log's range labels)
  --phase-sign S        +1 or -1, the demodulator's phase sign (default +1)
  --calib-static S      seconds of static data at the start for zero-velocity calibration (default 1)
  --min-coherence X     reject pairs below this coherence (default 0.8)
  --max-speed MPS       reject |v| above this (default 2)
  --no-interleave       sequential pairs only
  --linear              linear instead of exact inversion
  --no-gyro             no gyro compensation
  --median3             centred median-3 before the Kalman filter (offline only)
  --no-kalman           no Kalman filter
)";

int fail(const std::string& msg) {
  std::cerr << "rig-estimate: " << msg << "\n";
  return 2;
}

double num(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0') throw std::invalid_argument("option " + flag + ": '" + v + "' is not a number");
  return d;
}

void print_row(const char* name, const Score& s) {
  std::printf("  %-22s %9.5f %9.5f %8.4f %8.4f %+9.4f %7.4f %6zu %6zu %+5.0f ms\n", name, s.accepted_best.mse,
              s.accepted_zero.mse, s.all_best.mse, s.accepted_best.rmse, s.accepted_best.bias, s.accepted_best.std,
              s.accepted_best.n, s.rejected, s.best_shift_s * 1e3);
}

}  // namespace

int main(int argc, char** argv) {
  static const std::set<std::string> kValued = {"--out",          "--truth",         "--truth-time", "--truth-column",
                                                "--imu",          "--sensor-a",      "--sensor-b",   "--baseline",
                                                "--temp",         "--humidity",      "--odr",        "--phase-sign",
                                                "--calib-static", "--min-coherence", "--max-speed"};
  static const std::set<std::string> kSwitches = {"--no-interleave", "--linear", "--no-gyro", "--median3",
                                                  "--no-kalman"};
  std::map<std::string, std::string> opt;
  std::string log_path;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    }
    if (kSwitches.count(a)) {
      opt[a] = "1";
    } else if (kValued.count(a)) {
      if (i + 1 >= argc) return fail("option " + a + " needs a value");
      opt[a] = argv[++i];
    } else if (a.rfind("--", 0) == 0) {
      return fail("unknown option '" + a + "'\n" + kUsage);
    } else if (log_path.empty()) {
      log_path = a;
    } else {
      return fail("more than one log given ('" + log_path + "', '" + a + "')");
    }
  }
  if (log_path.empty()) return fail(std::string("no log given\n") + kUsage);

  try {
    PipelineOptions po;
    auto& ec = po.estimator;
    auto get = [&](const char* k, double& dst) {
      if (opt.count(k)) dst = num(k, opt[k]);
    };
    double sa = 0, sb = 1, odr = 0, sign = 1;
    get("--sensor-a", sa);
    get("--sensor-b", sb);
    get("--baseline", ec.baseline_m);
    get("--temp", ec.temperature_c);
    get("--humidity", ec.humidity_pct);
    get("--odr", odr);
    get("--phase-sign", sign);
    get("--calib-static", ec.calib_static_s);
    get("--min-coherence", ec.min_coherence);
    get("--max-speed", ec.max_speed_mps);
    if (sa < 0 || sb < 0 || sa != std::floor(sa) || sb != std::floor(sb))
      return fail("sensor ids must be integers >= 0");
    if (odr != 0 && odr != 2 && odr != 4 && odr != 8 && odr != 16 && odr != 32)
      return fail("--odr must be 2, 4, 8, 16 or 32");
    if (sign != 1 && sign != -1) return fail("--phase-sign must be +1 or -1");
    if (!(ec.baseline_m > 0 && ec.baseline_m < 1)) return fail("--baseline must be in (0, 1) m");
    ec.sensor_a = static_cast<int>(sa);
    ec.sensor_b = static_cast<int>(sb);
    ec.odr_div = static_cast<int>(odr);
    ec.phase_sign = sign;
    ec.interleave = !opt.count("--no-interleave");
    ec.exact_inversion = !opt.count("--linear");
    ec.gyro_compensation = !opt.count("--no-gyro");
    po.filter.median3 = opt.count("--median3") > 0;
    po.filter.kalman = !opt.count("--no-kalman");

    Series gyro, acc, truth;
    if (opt.count("--imu")) {
      gyro = load_series(opt["--imu"], "t_s", "gyro_y_rps");
      acc = load_series(opt["--imu"], "t_s", "acc_x_mps2");
      po.gyro_y = &gyro;
      po.acc_x = &acc;
    }
    if (opt.count("--truth")) {
      truth = load_series(opt["--truth"], opt.count("--truth-time") ? opt["--truth-time"] : "t_s",
                          opt.count("--truth-column") ? opt["--truth-column"] : "v_baseline_mps");
    }
    std::ifstream in(log_path, std::ios::binary);
    if (!in) return fail("cannot open log '" + log_path + "'");
    PipelineResult r = estimate_log(in, po);

    for (const auto& e : r.errors) {
      std::fprintf(stderr, "rig-estimate: %s:%zu: %s (line skipped)\n", log_path.c_str(), e.line, e.reason.c_str());
    }
    if (r.parse.errors > r.errors.size()) {
      std::fprintf(stderr, "rig-estimate: ... %zu malformed lines in all\n", r.parse.errors);
    }
    std::size_t acc_n = 0, pap_n = 0;
    for (const auto& e : r.estimates) {
      acc_n += e.accepted();
      pap_n += e.paper_accepted();
    }
    std::printf("%s: %zu records, %zu pairs (%zu accepted, paper %zu), f_op %.0f Hz, f_s %.0f Hz, c %.2f m/s\n",
                log_path.c_str(), static_cast<std::size_t>(r.stats.records), r.estimates.size(), acc_n, pap_n,
                r.carrier_hz, r.sample_rate_hz, r.speed_of_sound);

    if (opt.count("--out")) {
      std::ofstream out(opt["--out"]);
      if (!out) return fail("cannot write '" + opt["--out"] + "'");
      out << "index,t_s,tof_s,height_m,snr_db,coherence,interleaved,v_paper_mps,paper_reject,v_raw_mps,v_mps,reject\n";
      char line[320];
      for (const auto& e : r.estimates) {
        std::snprintf(line, sizeof line, "%llu,%.6f,%.7f,%.4f,%.1f,%.4f,%d,%.5f,%s,%.5f,%.5f,%s\n",
                      static_cast<unsigned long long>(e.index), e.t_s, e.tof_s, e.height_m, e.snr_db, e.coherence,
                      e.interleaved ? 1 : 0, e.v_paper, to_string(e.paper_reject), e.v_raw, e.v, to_string(e.reject));
        out << line;
      }
      if (!out) return fail("write error on '" + opt["--out"] + "'");
    }
    if (opt.count("--truth")) {
      const MethodScores ms = score_methods(r.estimates, truth);
      std::printf("  %-22s %9s %9s %8s %8s %9s %7s %6s %6s %8s\n", "method", "MSE", "MSE@0", "MSE all", "RMSE", "bias",
                  "std", "n", "rej", "shift");
      std::printf("  %-22s %9s %9s %8s %8s %9s %7s\n", "", "(m/s)^2", "(m/s)^2", "(m/s)^2", "m/s", "m/s", "m/s");
      print_row("paper (peak, quadratic)", ms.paper);
      print_row("batrig per pair", ms.raw);
      print_row("batrig filtered", ms.filtered);
    }
  } catch (const LogError& e) {
    return fail(log_path + ": " + e.what());
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  return 0;
}
