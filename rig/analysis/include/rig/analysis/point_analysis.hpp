#pragma once
// What one sweep point recorded, and its analysis: device clocks fitted onto the host clock,
// ground-truth velocity from mocap (centred difference over a 5-sample window, along the rail),
// both ultrasonic methods, optical flow and the onboard estimate scored against it. Pure
// computation on the recorded data; rigd runs it on a worker thread after the point.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/analysis/estimator.hpp"
#include "rig/analysis/scoring.hpp"
#include "rig/devices/crtp_drone.hpp"
#include "rig/devices/natnet_mocap_source.hpp"
#include "rig/devices/redswallow_kit.hpp"
#include "rig/sweep/sweep.hpp"
#include "rig/timesync/clock_fit.hpp"

namespace rig::analysis {

/// How late the host was during a point (not device evidence: it never fails a point by itself).
struct HostTiming {
  double io_stall_max_s = 0;     ///< the I/O thread's longest lateness during the recording
  double kit_arrival_gap_s = 0;  ///< longest stretch without a kit record arriving (host clock)
  double telemetry_arrival_gap_s = 0;
  /// Simulated bench: samples rig-sim sent later than a real device would during the recording
  /// (its LagMeter "behind" counts), and its devices' lag figures at the end of the point.
  uint64_t sim_behind = 0;
  double sim_behind_limit_ms = 0;   ///< what rig-sim counts as behind (its LagMeter::kBehindS)
  bool sim_status_unknown = false;  ///< rig-sim did not answer its status query around the point
  nlohmann::json sim_lag;
  nlohmann::json to_json() const {
    nlohmann::json j = {{"io_stall_max_ms", io_stall_max_s * 1e3},
                        {"kit_arrival_gap_ms", kit_arrival_gap_s * 1e3},
                        {"telemetry_arrival_gap_ms", telemetry_arrival_gap_s * 1e3}};
    if (sim_status_unknown) j["sim_status"] = "unknown";
    if (!sim_lag.is_null()) {
      j["sim_behind"] = sim_behind;
      j["sim_behind_limit_ms"] = sim_behind_limit_ms;
      j["sim_lag"] = sim_lag;
    }
    return j;
  }
};

struct PointRecording {
  std::vector<devices::KitRecord> pulses;
  std::vector<devices::MocapSample> mocap;
  std::vector<devices::TelemetrySample> telemetry;
  double host_static_end = 0;  ///< end of the at-rest segment (host clock)
  double height_m = 0.56, temperature_c = 20, humidity_pct = 50;
  protocols::RsHeader header;  ///< sensors as the kit reported them, with the readout window
  double kit_ready_s =
      0;  ///< trigger → record whole at the host (minimum gap + time on the link): what the tracker fits
  /// Device clocks on the host clock: the run's continuous trackers (timesync::ClockTracker), fitted
  /// when the point ended. The kit's is fitted at its data-ready instant (trigger + kit_ready_s).
  timesync::ClockFit kit_clock, mocap_clock, drone_clock;
  HostTiming host;
};

/// A calibration applied to a point (docs/calibration.md), as chosen for its height and motors
/// from the active calibration record: fixed zero-velocity phase offsets instead of those of the
/// point's own static lead, and the phase sign and effective baseline instead of the bench's.
/// The paper's method takes phi0_paper; batrig and batrig_raw take the rest; flow and onboard
/// take nothing. An empty optional keeps the uncalibrated behaviour for that value.
struct AppliedCalibration {
  int64_t id = 0;
  std::optional<double> phi0_batrig_rad, phi0_paper_rad, phase_sign, baseline_m;
  nlohmann::json to_json() const;
};

struct MethodResult {
  Score score;  ///< reported through headline(score): console, stored rows, API and page alike
  sweep::Verdict verdict = sweep::Verdict::kPass;
  bool graded = false;
};

struct PointAnalysis {
  timesync::ClockFit kit, mocap, drone;
  HostTiming host;                  ///< carried from the recording, stored with the point
  std::vector<Estimate> estimates;  ///< t_s converted to the host clock
  std::vector<double> truth_at_estimate;
  /// The series scored against each other, host clock: "truth", "flow", "onboard" → (t, v).
  std::map<std::string, std::vector<std::pair<double, double>>> series;
  std::map<std::string, MethodResult> methods;  ///< paper, batrig, batrig_raw, flow, onboard
  sweep::Verdict verdict = sweep::Verdict::kPass;
  std::vector<std::string> notes;
  /// Why this point's data cannot be graded (e.g. "alignment poor: evalkit residual 15.5 ms RMS");
  /// rigd stores such a point as "invalid": kept for inspection, never graded or summarised.
  std::vector<std::string> invalid;
  /// The zero-velocity offsets the estimator used [rad]: measured on the static lead, or given.
  std::optional<double> phi0_batrig, phi0_paper;
  std::optional<AppliedCalibration> calibration;  ///< what was applied, if anything
  /// The recording's context (recording_context.hpp), stored so the point can be analysed again.
  nlohmann::json recording;
};

/// Pure: the same recording gives the same analysis. Any thread (rigd runs it on a worker).
PointAnalysis analyse(const PointRecording& rec, const sweep::Sweep& sw, const sweep::Bench& bench,
                      const AppliedCalibration* calibration = nullptr);

}  // namespace rig::analysis
