#pragma once
// The parts of a PointRecording that are not rows of their own (pulses, mocap and telemetry are):
// the height and air, the end of the static lead, the kit's record latency, the kit's header
// (sensors, operating frequencies, readout window), the three clock fits, and the bench's kit
// constants the estimator used. rigd stores it with every analysed point (points.recording_json,
// schema v6) so the point can be analysed again later (rig/rescore) from what was stored alone.
// Pure; any thread.
// Errors: recording_from_context throws std::invalid_argument naming the field that is missing
// or of the wrong type.

#include <nlohmann/json.hpp>

#include "rig/analysis/point_analysis.hpp"
#include "rig/sweep/bench.hpp"

namespace rig::analysis {

/// The context of `r` as analysed with `kit` (the bench's sensor pair, baseline and phase sign).
nlohmann::json recording_context(const PointRecording& r, const sweep::KitBench& kit);

/// Fills everything of `r` but its pulses, mocap and telemetry from `j`; returns the kit constants.
sweep::KitBench recording_from_context(const nlohmann::json& j, PointRecording& r);

}  // namespace rig::analysis
