// Rescoring: rebuild, analyse with the other calibration, store as the next version.
#include <cmath>
#include <stdexcept>

#include "rig/calibration/record.hpp"
#include "rig/core/time.hpp"
#include "rig/rescore/rescore.hpp"
#include "rig/storage/run_writer.hpp"
#include "rig/storage/statement.hpp"

namespace rig::rescore {
namespace {

using nlohmann::json;
using storage::Statement;

struct RunRow {
  sweep::Sweep sweep;
  std::string bench, status;
};

RunRow run_row(storage::Db& db, int64_t run) {
  Statement q(db, "SELECT sweep_json, bench_id, status FROM runs WHERE id = ?");
  q.bind(1, run);
  if (!q.step()) throw std::out_of_range("no run " + std::to_string(run));
  return {sweep::sweep_from_json(json::parse(q.text(0)), "run " + std::to_string(run)), q.text(1), q.text(2)};
}

// What rigd itself would refuse to apply: a calibration to a calibration sweep (it measures its own
// offsets), or anything to a run still recording (its version would miss the points to come).
void check_rescorable(const RunRow& row, int64_t run, const json* record) {
  if (row.status == "running" || row.status == "paused")
    throw std::invalid_argument("run " + std::to_string(run) + " is still " + row.status + ": rescore it once it ends");
  if (record && row.sweep.is_calibration())
    throw std::invalid_argument("run " + std::to_string(run) +
                                " is a calibration sweep, which measures its own offsets: rescore it with no "
                                "calibration (null)");
  if (record && record->value("bench", "") != row.bench)
    throw std::invalid_argument("calibration " + std::to_string(record->value("id", int64_t{0})) +
                                " belongs to bench '" + record->value("bench", "") + "'; run " + std::to_string(run) +
                                " was recorded on '" + row.bench + "'");
}

// points.params_json as PointSpec::to_json wrote it.
sweep::PointSpec point_from_params(const json& j) {
  sweep::PointSpec p;
  p.index = j.value("index", 0);
  p.surface = j.value("surface", "");
  p.height_m = j.value("height_m", p.height_m);
  p.speed_mps = j.value("speed_mps", p.speed_mps);
  p.thrust = j.value("thrust", p.thrust);
  p.repeat = j.value("repeat", 0);
  return p;
}

RescoredPoint analyse_point(storage::Db& db, int64_t pid, const sweep::PointSpec& spec, const sweep::Sweep& sw,
                            const json* record) {
  analysis::PointRecording rec;
  sweep::Bench bench;
  bench.kit = load_recording(db, pid, rec);
  std::optional<analysis::AppliedCalibration> cal;
  if (record) cal = calibration::applied_for(*record, spec.height_m, spec.thrust > 0);
  const analysis::PointAnalysis a = analysis::analyse(rec, sw, bench, cal ? &*cal : nullptr);
  RescoredPoint p;
  p.point_id = pid;
  p.index = spec.index;
  p.surface = spec.surface;
  p.invalid = a.invalid;
  if (a.invalid.empty()) p.outcome = sweep::to_string(a.verdict);
  p.calib = storage::point_calib_json(a);
  p.methods = a.methods;
  return p;
}

json summary_of(const Rescore& r) {
  std::map<std::string, std::map<std::string, std::pair<double, int>>> acc;
  for (const auto& p : r.points) {
    if (!p.invalid.empty()) continue;
    for (const auto& [m, res] : p.methods) {
      const double mse = analysis::headline(res.score).best.mse;
      if (!std::isfinite(mse)) continue;
      auto& a = acc[m][p.surface.empty() ? "?" : p.surface];  // as run_summary
      a.first += mse;
      ++a.second;
    }
  }
  json out = json::object();
  for (const auto& [m, bys] : acc)
    for (const auto& [s, a] : bys) out[m][s] = {{"mse", a.first / a.second}, {"points", a.second}};
  return out;
}

}  // namespace

Rescore rescore_run(storage::Db& db, int64_t run, const json* record) {
  const RunRow row = run_row(db, run);
  check_rescorable(row, run, record);
  Rescore r;
  r.run = run;
  if (record) {
    r.calibration_id = record->value("id", int64_t{0});
    r.calibration_hash = record->value("hash", "");
  }
  Statement q(db, "SELECT id, params_json FROM points WHERE run_id = ? AND status IN ('done', 'invalid') ORDER BY idx");
  q.bind(1, run);
  while (q.step()) {
    const int64_t pid = q.integer(0);
    const sweep::PointSpec spec = point_from_params(json::parse(q.text(1)));
    try {
      r.points.push_back(analyse_point(db, pid, spec, row.sweep, record));
    } catch (const std::invalid_argument& e) {
      r.skipped.push_back({{"point", spec.index}, {"reason", e.what()}});
    } catch (const std::exception& e) {  // as after recording: the analysis fails this point only
      r.skipped.push_back({{"point", spec.index}, {"reason", std::string("analysis: ") + e.what()}});
    }
  }
  if (r.points.empty()) {
    std::string why = "run " + std::to_string(run) + " has no point that can be rescored";
    if (!r.skipped.empty())
      why += ": point " + r.skipped.front()["point"].dump() + ": " + r.skipped.front()["reason"].get<std::string>();
    throw std::invalid_argument(why);
  }
  return r;
}

json store_rescore(storage::Db& db, const Rescore& r, const std::string& who) {
  Statement v(db, "SELECT COALESCE(MAX(version), 1) + 1 FROM analyses WHERE run_id = ?");
  v.bind(1, r.run);
  v.step();
  const int64_t version = v.integer(0);
  const json summary = summary_of(r);
  const json doc = {{"summary", summary}, {"skipped", r.skipped}, {"calibration_hash", r.calibration_hash}};
  auto exec = [&db](const char* sql) {
    if (auto st = db.exec(sql); !st) throw std::runtime_error(std::string(sql) + ": " + st.error().what());
  };
  exec("BEGIN");
  const std::string created_at = iso_utc_now();
  try {
    Statement(db,
              "INSERT INTO analyses(run_id, version, calibration_id, created_at, created_by, summary_json) "
              "VALUES (?,?,?,?,?,?)")
        .bind(1, r.run)
        .bind(2, version)
        .bind(3, r.calibration_id ? storage::SqlValue(*r.calibration_id) : storage::SqlValue())
        .bind(4, created_at)
        .bind(5, who)
        .bind(6, doc.dump())
        .run();
    const int64_t aid = db.last_insert_id();
    Statement pt(db,
                 "INSERT INTO analysis_points(analysis_id, point_id, outcome, invalid, calib_json) VALUES (?,?,?,?,?)");
    Statement m(db,
                "INSERT INTO analysis_metrics(analysis_id, point_id, method, n, rejected, mse, rmse, bias, std, "
                "mse_all, shift_s, verdict, mse_zero_shift) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)");
    for (const auto& p : r.points) {
      std::string invalid;
      for (const auto& w : p.invalid) invalid += (invalid.empty() ? "" : "; ") + w;
      pt.bind(1, aid).bind(2, p.point_id).bind(3, p.outcome).bind(4, invalid).bind(5, p.calib.dump()).run();
      for (const auto& [name, res] : p.methods)
        storage::bind_method_metrics(m.bind(1, aid).bind(2, p.point_id).bind(3, name), 4, res, p.invalid.empty()).run();
    }
    exec("COMMIT");
  } catch (...) {
    (void)db.exec("ROLLBACK");
    throw;
  }
  return {{"run", r.run},
          {"version", version},
          {"original", false},
          {"calibration_id", r.calibration_id ? json(*r.calibration_id) : json()},
          {"calibration_hash", r.calibration_hash},
          {"created_at", created_at},
          {"created_by", who},
          {"points_rescored", r.points.size()},
          {"skipped", r.skipped},
          {"summary", summary}};
}

}  // namespace rig::rescore
