#pragma once
// A calibration record: what a calibration sweep's run measured about the rig, each value with its
// uncertainty and the points it came from (docs/calibration.md).
//
//   {"bench", "created_at", "source_run", "identity": {"sensor_model", "kit_firmware",
//    "sensors": {"0": {"fop_hz"}, ...}},
//    "values": {
//      "phi0": [{"height_m", "motors": "on"|"off", "batrig_rad": V, "paper_rad": V, "points": [...]}],
//      "velocity_scale": V, "phase_sign": {"value", "evidence"}, "baseline_m": V + "nominal",
//      "fop_hz": {"0": V, ...}, "kit_clock_drift_ppm": V, "natnet_latency_s": V},
//    "not_measured": ["...: why"]}
// where V = {"value", "uncertainty", "n", "points"}. A stored record also has "id" (its version)
// and "hash" (record_hash). Uncertainties are one standard error of the mean over the points
// (the spread between points, so run-to-run scatter counts, not only the samples within one).
// Pure functions over a connection or JSON: any thread. Errors: derive_record throws
// std::runtime_error naming what the run lacks.

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/analysis/point_analysis.hpp"
#include "rig/storage/store.hpp"

namespace rig::calibration {

/// Derives the record from the stored rows of a finished calibration run.
nlohmann::json derive_record(storage::Db& db, int64_t run);

/// sha256 (hex) of the record's canonical JSON (sorted keys, no spaces) without "id", "hash",
/// "active" and activation fields: equal values give equal hashes.
std::string record_hash(const nlohmann::json& record);

/// What a point at `height_m` with the motors on or off applies: φ0 interpolated linearly in height
/// between the record's heights for those motors (nearest outside them; the other motors' values
/// when none were measured), the phase sign and the effective baseline.
analysis::AppliedCalibration applied_for(const nlohmann::json& record, double height_m, bool motors_on);

/// Value by value, what changed from `a` to `b`: {"name": {"a", "b", "delta", "sigma", "z"}} with
/// sigma = √(u_a² + u_b²) and z = delta / sigma (null without uncertainties). φ0 deltas wrap to ±π.
nlohmann::json compare(const nlohmann::json& a, const nlohmann::json& b);

}  // namespace rig::calibration
