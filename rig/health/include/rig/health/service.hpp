#pragma once
// Rig health inside rigd (docs/health.md): after a judged job's run, its metrics are compared with
// the job's baseline on a reader thread (judge.hpp), the state moves (state.hpp) and the row is
// stored through the writer; a technician clears a degraded or quarantined rig. A quarantined rig
// refuses every job that is not a calibration sweep (refuses()). Each change is an event "health"
// ({"event": "judged"|"baseline"|"cleared", "state", "run", "job", "level", "moved", "who"}).
// Threading: I/O thread only; `done` and `emit` run there.
// A judgement or a clearing moves the state at once on the I/O thread (then the row is stored), so
// two never work from the same old state; a baseline or a skipped judgement leaves it as it is.
// Errors: clear: kRejected (nothing to clear), kInvalidArgument (no reason), kPermanent (the row
// was not stored). judge: a run that cannot be judged (no graded point in either run, no shared
// cell, the reader queue full) is recorded as judged "skipped" with the reason; the health does
// not move; a row not stored gives {"error"}.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <nlohmann/json.hpp>

#include "rig/core/result.hpp"
#include "rig/health/state.hpp"
#include "rig/storage/reader_pool.hpp"
#include "rig/storage/store.hpp"

namespace rig::health {

struct Baseline {
  std::optional<int64_t> run;  ///< a given run
  bool first = false;          ///< the job's own first finished run
};

struct Finding;

class HealthService {
 public:
  using Emit = std::function<void(const nlohmann::json& data, const std::string& who)>;
  HealthService(boost::asio::io_context& io, storage::Writer& writer, storage::ReaderPool& readers, std::string bench,
                Emit emit);
  ~HealthService();

  /// At start-up, on the caller's connection.
  void load(storage::Db& db);
  /// Judges job `job`'s run `run` against `baseline`; `done` gets the stored row's summary
  /// ({"event", "state", "level", "moved", "baseline_run", ...}).
  void judge(const std::string& job, int64_t run, const Baseline& baseline, std::function<void(nlohmann::json)> done);
  void clear(const std::string& who, const std::string& why, std::function<void(Result<nlohmann::json>)> done);
  /// Why a job's sweep may not run now (quarantined and not a calibration sweep), or nullopt.
  std::optional<std::string> refuses(bool calibration_sweep) const;
  const HealthState& state() const { return state_; }
  const std::string& bench() const { return bench_; }

 private:
  LogRow judged_row(const Finding& f, const std::string& job, int64_t run);
  void store(LogRow row, std::function<void(Result<nlohmann::json>)> done);

  boost::asio::io_context& io_;
  storage::Writer& writer_;
  storage::ReaderPool& readers_;
  std::string bench_;
  Emit emit_;
  HealthState state_;
  std::shared_ptr<int> alive_ = std::make_shared<int>(0);  ///< completions run only while this lives
};

}  // namespace rig::health
