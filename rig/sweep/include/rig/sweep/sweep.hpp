#pragma once
// Sweep files (fixtures/sweeps/*.json): the experiment a run executes. Axes over surface,
// height, speed, motor thrust and repetitions (or an explicit point list), the per-point motion
// profile (back and forth between two rail positions at constant speed, with the stand's
// acceleration), the pulse schedule, estimator settings, per-method limits that grade each point
// pass / marginal / fail, and the fault policy. Loading validates everything and names the file
// and field; plan() then checks the sweep against a bench (soft limits, speeds, thrust, heights)
// before anything moves, orders the points to minimise manual changeovers, lists those
// changeovers and estimates the duration. Plain values; any thread.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/sweep/bench.hpp"

namespace rig::sweep {

struct PointSpec {
  int index = 0;  ///< position in the file's expansion (stable across resume)
  std::string surface;
  double height_m = 0.56, speed_mps = 1.0, thrust = 0.0;
  int repeat = 0;
  nlohmann::json to_json() const;
};

struct Profile {
  double x_from_mm = -600, x_to_mm = -200;  ///< machine X of the two ends
  int legs = 4;                             ///< one leg = one pass from end to end
  double settle_s = 1.0;                    ///< motors spun up, before recording
  double static_s = 1.0;                    ///< recorded at rest first (zero-velocity calibration)
};

struct PulseSpec {
  int odr_div = 2, samples = 330, first = 0, count = 0;  ///< odr_div 0: fastest that fits the echo
  bool binary = true;
  bool interleave = true;  ///< alternating A→B, B→A … (A→B→A triples) vs sequential pairs
};

struct Limit {
  double pass = 0, marginal = 0;  ///< ≤ pass: pass; ≤ marginal: marginal; above: fail
};
struct MethodLimits {
  std::optional<Limit> mse, abs_bias, std, rejection_rate;
};

enum class FaultPolicy { kPause, kSkip, kAbort };

struct Sweep {
  std::string name, description, origin;
  std::vector<PointSpec> points;
  Profile profile;
  PulseSpec pulses;
  double min_coherence = 0.8, max_speed_mps = 2.0;
  std::map<std::string, MethodLimits> limits;  ///< "paper", "batrig", "flow", "onboard"
  FaultPolicy on_fault = FaultPolicy::kPause;
  double changeover_estimate_s = 120;  ///< operator time per manual changeover (for the estimate)
  /// "test" (results graded, the active calibration applied) or "calibration" (analysed from each
  /// point's own static lead, then a calibration record is derived from the run: docs/calibration.md).
  std::string kind = "test";
  bool is_calibration() const { return kind == "calibration"; }
  nlohmann::json source;  ///< the file as read (stored with the run)
};

/// The ODR divider a point at `height_m` records with: the sweep's, or for 0 the fastest of
/// 2, 4, 8 whose 340-sample record still holds the echo at 2h/c and its tail (else 8).
int effective_odr_div(const PulseSpec& p, double height_m);

Sweep sweep_from_json(const nlohmann::json& j, const std::string& origin);
Sweep load_sweep(const std::string& path);

struct Changeover {
  std::size_t before = 0;            ///< position in Plan::order
  std::vector<std::string> actions;  ///< e.g. "swap the surface: table → carpet"
};

struct Plan {
  std::vector<PointSpec> order;
  std::vector<Changeover> changeovers;
  std::vector<double> point_duration_s;
  double duration_s = 0;
  std::vector<std::string> problems;  ///< empty: the sweep can run on this bench
  bool ok() const { return problems.empty(); }
  nlohmann::json to_json() const;
};

/// Orders, checks and estimates. `start_surface`/`start_height` describe the bench now (the first
/// point needs a changeover if they differ).
Plan plan(const Sweep& s, const Bench& b, const std::string& start_surface, double start_height_m);

/// One leg's duration with a trapezoidal profile [s].
double leg_duration(double distance_m, double speed_mps, double accel_mps2);

enum class Verdict { kPass, kMarginal, kFail };
const char* to_string(Verdict v);
Verdict grade(double value, const Limit& l);

}  // namespace rig::sweep
