#pragma once
// The run/point/row writes rigd makes, as jobs for the storage writer thread. A point's rows are
// written inside one transaction opened by begin_point and closed by commit_point (or rolled
// back by abort_point), so a crash leaves the point absent and the run resumable.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "point_analysis.hpp"
#include "rig/storage/store.hpp"

namespace rig::app {

struct RunInfo {
  int64_t id = 0;
  bool resumed = false;
  std::vector<int> done;  ///< point indices already committed
};

/// Creates a run, or (resume) reopens the newest unfinished run of this sweep on this bench.
Result<RunInfo> open_run(storage::Db& db, const sweep::Sweep& sw, const sweep::Bench& bench,
                         const nlohmann::json& provenance, bool resume);
void log_event(storage::Writer& w, int64_t run, const std::string& kind, const std::string& who,
               const nlohmann::json& detail);
void begin_point(storage::Writer& w, int64_t run, const sweep::PointSpec& p);
void store_pulse(storage::Writer& w, int seq, const devices::KitRecord& r);
void store_mocap(storage::Writer& w, const devices::MocapSample& m);
void store_telemetry(storage::Writer& w, const devices::TelemetrySample& s);
/// Writes the point row, estimates, metrics and alignment, fixes up the streamed rows' point id,
/// and commits. `status`: done, failed or skipped.
void commit_point(storage::Writer& w, int64_t run, const sweep::PointSpec& p, const std::string& status,
                  const std::string& reason, const PointAnalysis* a);
void abort_point(storage::Writer& w);
void finish_run(storage::Writer& w, int64_t run, const std::string& status, const std::string& outcome);

}  // namespace rig::app
