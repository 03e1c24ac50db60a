#include <sqlite3.h>

#include <iterator>

#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"

namespace rig::storage {
namespace {

// Version 1. Times: host steady/wall seconds as REAL; device clocks as given; IQ as little-endian
// int16 (Q, I) pairs.
const char* kV1 = R"SQL(
CREATE TABLE runs (
  id INTEGER PRIMARY KEY,
  created_at TEXT NOT NULL,
  sweep_name TEXT NOT NULL,
  sweep_json TEXT NOT NULL,
  bench_id TEXT NOT NULL,
  config_json TEXT NOT NULL,
  provenance_json TEXT NOT NULL,
  status TEXT NOT NULL,            -- running, paused, finished, aborted
  outcome TEXT,                    -- pass, marginal, fail
  resumed INTEGER NOT NULL DEFAULT 0,
  finished_at TEXT
);
CREATE TABLE points (
  id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(id),
  idx INTEGER NOT NULL,
  params_json TEXT NOT NULL,
  status TEXT NOT NULL,            -- recording, done, failed, invalid (recorded, not graded), skipped
  outcome TEXT,
  reason TEXT,
  started_at TEXT,
  finished_at TEXT,
  UNIQUE (run_id, idx)
);
CREATE TABLE pulses (
  point_id INTEGER NOT NULL REFERENCES points(id),
  seq INTEGER NOT NULL,
  tx INTEGER NOT NULL, rx INTEGER NOT NULL,
  kit_time_us INTEGER NOT NULL,
  host_time REAL NOT NULL,
  first_sample INTEGER NOT NULL,
  iq BLOB NOT NULL
);
CREATE INDEX pulses_point ON pulses(point_id, seq);
CREATE TABLE estimates (
  point_id INTEGER NOT NULL REFERENCES points(id),
  seq INTEGER NOT NULL,
  t REAL NOT NULL,
  v_paper REAL, v_raw REAL, v REAL,
  coherence REAL, snr_db REAL, height_m REAL,
  reject TEXT, paper_reject TEXT,
  v_truth REAL
);
CREATE INDEX estimates_point ON estimates(point_id, t);
CREATE TABLE mocap (
  point_id INTEGER NOT NULL REFERENCES points(id),
  t REAL NOT NULL, host_time REAL NOT NULL,
  x REAL, y REAL, z REAL, tracked INTEGER NOT NULL
);
CREATE INDEX mocap_point ON mocap(point_id, t);
CREATE TABLE telemetry (
  point_id INTEGER NOT NULL REFERENCES points(id),
  t REAL NOT NULL, host_time REAL NOT NULL,
  name TEXT NOT NULL, value REAL
);
CREATE INDEX telemetry_point ON telemetry(point_id, name, t);
CREATE TABLE metrics (
  point_id INTEGER NOT NULL REFERENCES points(id),
  method TEXT NOT NULL,            -- paper, batrig_raw, batrig, flow, onboard
  n INTEGER, rejected INTEGER,
  mse REAL, rmse REAL, bias REAL, std REAL, mse_all REAL, shift_s REAL,
  verdict TEXT,
  PRIMARY KEY (point_id, method)
);
CREATE TABLE alignment (
  point_id INTEGER NOT NULL REFERENCES points(id),
  device TEXT NOT NULL,
  offset_s REAL, drift_ppm REAL, residual_rms_s REAL, n INTEGER, poor INTEGER NOT NULL,
  PRIMARY KEY (point_id, device)
);
CREATE TABLE events (
  id INTEGER PRIMARY KEY,
  run_id INTEGER,
  at TEXT NOT NULL,
  kind TEXT NOT NULL,              -- command, operator, fault, state
  who TEXT,
  detail_json TEXT NOT NULL
);
CREATE INDEX events_run ON events(run_id, id);
)SQL";

// Version 2: the peak phases behind the paper's method (its phase plot), and the velocity series
// each method was scored on (ground truth, optical flow, onboard estimate) on the host clock, so
// the API plots exactly what was scored.
const char* kV2 = R"SQL(
ALTER TABLE estimates ADD COLUMN phase_a REAL;
ALTER TABLE estimates ADD COLUMN phase_b REAL;
CREATE TABLE series (
  point_id INTEGER NOT NULL REFERENCES points(id),
  kind TEXT NOT NULL,              -- truth, flow, onboard
  t REAL NOT NULL, v REAL
);
CREATE INDEX series_point ON series(point_id, kind, t);
CREATE INDEX runs_created ON runs(created_at, id);
)SQL";

// Version 3: the kit's measured operating frequency per sensor of a run (was only in the event
// log, whence older runs are filled in), the headline's zero-shift MSE beside the best-shift one, and
// how late the host was during each point.
const char* kV3 = R"SQL(
CREATE TABLE run_sensors (
  run_id INTEGER NOT NULL REFERENCES runs(id),
  sensor_id INTEGER NOT NULL,
  fop_hz INTEGER NOT NULL,         -- as the kit measured it at connect
  PRIMARY KEY (run_id, sensor_id)
);
ALTER TABLE metrics ADD COLUMN mse_zero_shift REAL;
ALTER TABLE points ADD COLUMN host_timing_json TEXT;   -- how late the host was (HostTiming)
INSERT OR IGNORE INTO run_sensors(run_id, sensor_id, fop_hz)
  SELECT e.run_id, CAST(f.key AS INTEGER), f.value FROM events e, json_each(e.detail_json, '$.measured_fop_hz') f
  WHERE e.run_id IS NOT NULL AND e.detail_json LIKE '%measured_fop_hz%';
)SQL";

// Version 4: nightly jobs (rig/jobs): each job as rigd last saw it, with the planner's state and
// the run it has open (resumed after a restart), and the history of every decision and outcome.
const char* kV4 = R"SQL(
CREATE TABLE jobs (
  name TEXT PRIMARY KEY,
  spec_json TEXT NOT NULL,         -- the job as loaded (a file's contents, or an API body)
  source TEXT NOT NULL,            -- the job file's path, or 'api'
  enabled INTEGER,                 -- set by rigctl job enable/disable; NULL: the job's own
  state_json TEXT NOT NULL,        -- the planner's JobState
  run_id INTEGER,                  -- the run the job has started and not yet seen end
  updated_at TEXT NOT NULL
);
CREATE TABLE job_history (
  id INTEGER PRIMARY KEY,
  job TEXT NOT NULL,
  at TEXT NOT NULL,                -- when rigd recorded it (the job clock)
  due TEXT,                        -- the due time it concerns
  kind TEXT NOT NULL,              -- started, deferred, missed, refused, finished, report, notified, enabled, ...
  run_id INTEGER,
  detail_json TEXT NOT NULL
);
CREATE INDEX job_history_job ON job_history(job, id);
)SQL";

// Version 5: calibration records (rig/calibration), versioned per bench with a content hash, one
// active per bench; which one each run applied, and per point the zero-velocity offsets it
// measured on its static lead or was given.
const char* kV5 = R"SQL(
CREATE TABLE calibrations (
  id INTEGER PRIMARY KEY,          -- the version: increases with every record, on every bench
  bench_id TEXT NOT NULL,
  created_at TEXT NOT NULL,
  source_run INTEGER REFERENCES runs(id),
  record_json TEXT NOT NULL,       -- the record (values with uncertainties and their points)
  hash TEXT NOT NULL,              -- sha256 of the record's canonical JSON without id and hash
  active INTEGER NOT NULL DEFAULT 0,
  activated_at TEXT, activated_by TEXT
);
CREATE INDEX calibrations_bench ON calibrations(bench_id, id);
CREATE TABLE calibration_log (     -- every activation and roll-back
  id INTEGER PRIMARY KEY,
  bench_id TEXT NOT NULL, calibration_id INTEGER NOT NULL, at TEXT NOT NULL, who TEXT NOT NULL, why TEXT
);
ALTER TABLE runs ADD COLUMN calibration_id INTEGER;   -- the calibration the run applied (NULL: none)
ALTER TABLE points ADD COLUMN calib_json TEXT;        -- offsets measured or applied (docs/calibration.md)
)SQL";

// Version 6: what a re-analysis needs besides the rows (analysis::recording_context), and the
// analysis versions a rescore writes (rig/rescore): version 1 is the run's own analysis (points,
// metrics), never overwritten; every rescore adds the next version with its calibration.
const char* kV6 = R"SQL(
ALTER TABLE points ADD COLUMN recording_json TEXT;    -- NULL: recorded before v6, cannot be rescored
CREATE TABLE analyses (
  id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(id),
  version INTEGER NOT NULL,        -- 2, 3, ...: 1 is the run's own
  calibration_id INTEGER,          -- the calibration applied (NULL: each point's static lead)
  created_at TEXT NOT NULL,
  created_by TEXT NOT NULL,
  summary_json TEXT NOT NULL,      -- per method and surface, as the run's summary
  UNIQUE (run_id, version)
);
CREATE TABLE analysis_points (
  analysis_id INTEGER NOT NULL REFERENCES analyses(id),
  point_id INTEGER NOT NULL REFERENCES points(id),
  outcome TEXT, invalid TEXT, calib_json TEXT,
  PRIMARY KEY (analysis_id, point_id)
);
CREATE TABLE analysis_metrics (
  analysis_id INTEGER NOT NULL REFERENCES analyses(id),
  point_id INTEGER NOT NULL REFERENCES points(id),
  method TEXT NOT NULL,
  n INTEGER, rejected INTEGER,
  mse REAL, rmse REAL, bias REAL, std REAL, mse_all REAL, shift_s REAL, mse_zero_shift REAL,
  verdict TEXT,
  PRIMARY KEY (analysis_id, point_id, method)
);
)SQL";

// Version 7: rig health (rig/health): every judgement of a job's run against its baseline, every
// technician's clearing; the bench's health is its newest row.
const char* kV7 = R"SQL(
CREATE TABLE health_log (
  id INTEGER PRIMARY KEY,
  bench_id TEXT NOT NULL,
  at TEXT NOT NULL,
  event TEXT NOT NULL,             -- judged, baseline (the run is its own reference), cleared
  state TEXT NOT NULL,             -- good, degraded, quarantined: the health after this row
  degraded_runs INTEGER NOT NULL,  -- judged runs degraded in a row
  run_id INTEGER, job TEXT, baseline_run INTEGER,
  detail_json TEXT NOT NULL,       -- the judgement (metrics with ratios and intervals)
  who TEXT, why TEXT
);
CREATE INDEX health_log_bench ON health_log(bench_id, id);
)SQL";

// Version 8: Motive's own latency per mocap frame (mid-exposure → transmit), which a calibration
// record reports as the NatNet latency.
const char* kV8 = R"SQL(
ALTER TABLE mocap ADD COLUMN latency_s REAL;
)SQL";

// Migration steps in order: step k takes the schema from version k to k + 1.
const char* const kSteps[] = {kV1, kV2, kV3, kV4, kV5, kV6, kV7, kV8};
static_assert(std::size(kSteps) == kSchemaVersion);

}  // namespace

Status migrate(Db& db) {
  int version = 0;
  try {
    Statement q(db, "PRAGMA user_version");
    if (q.step()) version = static_cast<int>(q.integer(0));
  } catch (const SqlError& e) {
    return Error{Errc::kPermanent, e.what()};
  }
  if (version > kSchemaVersion) {
    return Error{Errc::kPermanent, "database schema version " + std::to_string(version) + " is newer than this rigd (" +
                                       std::to_string(kSchemaVersion) + ")"};
  }
  for (int v = version; v < kSchemaVersion; ++v) {
    const std::string sql =
        std::string("BEGIN;") + kSteps[v] + "PRAGMA user_version = " + std::to_string(v + 1) + "; COMMIT;";
    if (auto s = db.exec(sql); !s) {
      db.exec("ROLLBACK");
      return Error{s.error().code,
                   "migrating the schema to version " + std::to_string(v + 1) + ": " + s.error().message};
    }
  }
  return ok_status();
}

}  // namespace rig::storage
