#pragma once
// Re-scoring a stored run with another calibration (docs/calibration.md §5): every analysed point
// is rebuilt from its stored rows (pulses, mocap, telemetry, points.recording_json) and analysed
// again, exactly as rigd analysed it after recording, but with the given calibration record (or
// none: each point's own static lead). The result is stored as the run's next analysis version
// (tables analyses, analysis_points, analysis_metrics); the run's own analysis (version 1: points,
// metrics) is never touched.
// Threading: rescore_run on a reader connection (it reads and computes: seconds for a run of a
// few points), store_rescore on the writer thread; the queries on any reader connection.
// Errors: std::out_of_range for a run or version that does not exist; std::invalid_argument when
// the run cannot be rescored (still recording; a calibration sweep given a calibration; another
// bench's calibration; no point stored its recording context: recorded before schema 6, or a
// context that does not parse, naming the point and field). A point whose analysis throws is
// listed as skipped, as a point whose analysis failed after recording fails alone.
// The rebuilt recording carries what analysis::analyse reads; record fields it does not read
// (range, amplitude, annotation; mocap frame and orientation; the telemetry block) are not
// restored: an analysis that starts reading them must store them first.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/analysis/point_analysis.hpp"
#include "rig/storage/store.hpp"

namespace rig::rescore {

struct RescoredPoint {
  int64_t point_id = 0;
  int index = 0;
  std::string surface;
  std::string outcome;               ///< pass/marginal/fail; empty when the point is invalid
  std::vector<std::string> invalid;  ///< why it cannot be graded (as the original analysis says)
  nlohmann::json calib;              ///< offsets used and the calibration applied (as points.calib_json)
  std::map<std::string, analysis::MethodResult> methods;
};

struct Rescore {
  int64_t run = 0;
  std::optional<int64_t> calibration_id;  ///< nullopt: uncalibrated (static leads)
  std::string calibration_hash;
  std::vector<RescoredPoint> points;
  std::vector<nlohmann::json> skipped;  ///< {"point", "reason"}: points that could not be rebuilt
};

/// The stored recording of one point (pulses in order, mocap, telemetry samples, context); returns
/// the bench kit constants it was analysed with. Throws std::invalid_argument (no context).
sweep::KitBench load_recording(storage::Db& db, int64_t point_id, analysis::PointRecording& rec);

/// Analyses every done or invalid point of `run` again; `record` is a calibration record
/// (calibration::get_record) or null. The run's bench must be the record's.
Rescore rescore_run(storage::Db& db, int64_t run, const nlohmann::json* record);

/// Stores `r` as the run's next version; returns its summary (get_analysis's fields without the
/// points, with "points_rescored", their number).
nlohmann::json store_rescore(storage::Db& db, const Rescore& r, const std::string& who);

/// The run's analysis versions: 1 (its own) and every rescore, oldest first.
nlohmann::json list_analyses(storage::Db& db, int64_t run);
/// One version with its points and their metrics per method; version 1 reads the run's own rows.
nlohmann::json get_analysis(storage::Db& db, int64_t run, int64_t version);

}  // namespace rig::rescore
