#pragma once
// The rows rigd writes for a run, as jobs for the storage writer thread. RunWriter owns the open
// point's transaction: begin_point opens it and inserts the point row ('recording'), the streamed
// pulse/mocap/telemetry rows reference it, commit_point writes the analysis and commits, and
// abort_point (or any failed row) rolls it back. A crash leaves the open point absent and the run
// resumable; everything committed before is intact.
//
// Threading: call from one thread (rigd's I/O thread); the work runs in order on the writer
// thread, which alone touches the open point's state. Nothing here blocks.
// Errors: a row that fails (SQLite error, disk full) marks the open point failed; its later rows
// are skipped and commit_point rolls back and reports the first error to `done`. Completions run
// on the writer thread: post them to the caller's thread.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/analysis/point_analysis.hpp"
#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"
#include "rig/sweep/bench.hpp"
#include "rig/sweep/sweep.hpp"

namespace rig::storage {

struct RunInfo {
  int64_t id = 0;
  bool resumed = false;
  std::vector<int> done;                      ///< point indices already committed
  std::size_t failed = 0, invalid = 0;        ///< of those, failed and invalid ones (a resumed run's exit code)
  std::size_t not_passed = 0;                 ///< of the done ones, those graded marginal or fail
  std::optional<nlohmann::json> calibration;  ///< resumed: the calibration record the run applies
};

/// The paper-style table of a run: summary[method][surface] = mean headline MSE over its done
/// points (analysis::headline, as stored in metrics.mse). The one definition of that table: rigd's
/// console and its "finished" event, and the API's run view, all read it from here.
nlohmann::json run_summary(Db& db, int64_t run);

/// A run's outcome from its stored points: "fail" when it did not finish (status other than
/// "finished") or a point failed, is invalid (not graded) or was graded fail; else "marginal"
/// when a point was graded marginal; else "pass". Writer thread or a reader.
std::string run_outcome(Db& db, int64_t run, const std::string& status);

/// A method's stored figures (the headline) bound to columns col..col+9 of `m`, in the order n,
/// rejected, mse, rmse, bias, std, mse_all, shift_s, verdict, mse_zero_shift; `graded` false (an
/// invalid point) stores no verdict. The one mapping of a result to rows: the run's own metrics
/// and every rescored version's (rig/rescore).
Statement& bind_method_metrics(Statement& m, int col, const analysis::MethodResult& r, bool graded);
/// The point's zero-velocity offsets and the calibration it applied (points.calib_json).
nlohmann::json point_calib_json(const analysis::PointAnalysis& a);

class RunWriter {
 public:
  explicit RunWriter(Writer& w);
  ~RunWriter();

  /// Creates a run, or (resume) reopens the newest unfinished run of this sweep on this bench.
  void open_run(const sweep::Sweep& sw, const sweep::Bench& bench, const nlohmann::json& provenance, bool resume,
                std::function<void(Result<RunInfo>)> done);
  /// The kit's measured operating frequency per sensor id (table run_sensors).
  void record_sensors(int64_t run, const std::map<int, uint32_t>& fop_hz);
  void log_event(int64_t run, const std::string& kind, const std::string& who, const nlohmann::json& detail);

  void begin_point(int64_t run, const sweep::PointSpec& p);
  void pulse(int seq, const devices::KitRecord& r);
  void mocap(const devices::MocapSample& m);
  void telemetry(const devices::TelemetrySample& s);
  /// Writes the point's status (done, failed or skipped), and with an analysis its estimates,
  /// series, metrics (headline figures) and alignment; fixes the streamed rows' point and commits.
  /// A point that failed before begin_point is opened here.
  void commit_point(int64_t run, const sweep::PointSpec& p, const std::string& status, const std::string& reason,
                    std::shared_ptr<const analysis::PointAnalysis> a, Writer::Done done = nullptr);
  void abort_point();
  /// Ends the run: its status, and its outcome from every stored point, whichever process
  /// recorded it (run_outcome).
  void finish_run(int64_t run, const std::string& status);

  Writer& writer() { return w_; }

 private:
  struct Open;  // writer-thread state: the open point, its cached statements, its first error
  Writer& w_;
  std::shared_ptr<Open> open_;
};

}  // namespace rig::storage
