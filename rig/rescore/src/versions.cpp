// A run's analysis versions as the API shows them: version 1 from the run's own rows, later ones
// from the rescore tables, in one shape so a client compares them field by field.
#include <stdexcept>

#include "rig/rescore/rescore.hpp"
#include "rig/storage/run_writer.hpp"
#include "rig/storage/statement.hpp"

namespace rig::rescore {
namespace {

using nlohmann::json;
using storage::query_rows;

json original(storage::Db& db, int64_t run) {
  const json rows = query_rows(db, "SELECT created_at, calibration_id FROM runs WHERE id = ?", {run});
  if (rows.empty()) throw std::out_of_range("no run " + std::to_string(run));
  return {{"run", run},
          {"version", 1},
          {"original", true},
          {"calibration_id", rows[0]["calibration_id"]},
          {"created_at", rows[0]["created_at"]},
          {"created_by", "rigd"},
          {"summary", storage::run_summary(db, run)}};
}

json rescored(const json& row, int64_t run) {
  const json doc = storage::json_or_null(row["summary_json"]);
  return {{"run", run},
          {"version", row["version"]},
          {"original", false},
          {"calibration_id", row["calibration_id"]},
          {"calibration_hash", doc.is_object() ? doc.value("calibration_hash", "") : ""},
          {"created_at", row["created_at"]},
          {"created_by", row["created_by"]},
          {"summary", doc.is_object() ? doc.value("summary", json::object()) : json::object()},
          {"skipped", doc.is_object() ? doc.value("skipped", json::array()) : json::array()}};
}

// Points and their metrics: `points_sql` and `metrics_sql` take one argument (run or analysis).
json points_of(storage::Db& db, const std::string& points_sql, const std::string& metrics_sql, int64_t key) {
  json points = query_rows(db, points_sql, {key});
  std::map<int64_t, std::size_t> by_id;
  for (std::size_t i = 0; i < points.size(); ++i) {
    auto& p = points[i];
    const json params = storage::json_or_null(p["params_json"]);
    p.erase("params_json");
    p["surface"] = params.is_object() ? params.value("surface", "") : "";
    p["height_m"] = params.is_object() ? params.value("height_m", 0.0) : 0.0;
    p["calibration"] = storage::json_or_null(p["calib_json"]);
    p.erase("calib_json");
    p["metrics"] = json::object();
    by_id[p["point_id"].get<int64_t>()] = i;
  }
  for (auto& m : query_rows(db, metrics_sql, {key})) {
    const auto it = by_id.find(m["point_id"].get<int64_t>());
    if (it == by_id.end()) continue;
    const std::string method = m["method"];
    m.erase("point_id");
    m.erase("method");
    points[it->second]["metrics"][method] = std::move(m);
  }
  return points;
}

constexpr const char* kMetricColumns =
    "m.point_id, m.method, m.n, m.rejected, m.mse, m.rmse, m.bias, m.std, m.mse_all, m.mse_zero_shift, m.shift_s, "
    "m.verdict";

}  // namespace

json list_analyses(storage::Db& db, int64_t run) {
  json out = json::array({original(db, run)});
  for (const auto& row :
       query_rows(db,
                  "SELECT version, calibration_id, created_at, created_by, summary_json FROM analyses "
                  "WHERE run_id = ? ORDER BY version",
                  {run}))
    out.push_back(rescored(row, run));
  return out;
}

json get_analysis(storage::Db& db, int64_t run, int64_t version) {
  if (version == 1) {
    json a = original(db, run);
    a["points"] = points_of(db,
                            "SELECT id AS point_id, idx AS \"index\", params_json, outcome, "
                            "CASE WHEN status = 'invalid' THEN reason ELSE '' END AS invalid, calib_json "
                            "FROM points WHERE run_id = ? AND status IN ('done', 'invalid') ORDER BY idx",
                            std::string("SELECT ") + kMetricColumns +
                                " FROM metrics m JOIN points p ON p.id = m.point_id WHERE p.run_id = ?",
                            run);
    return a;
  }
  const json rows = query_rows(db,
                               "SELECT id, version, calibration_id, created_at, created_by, summary_json FROM analyses "
                               "WHERE run_id = ? AND version = ?",
                               {run, version});
  if (rows.empty())
    throw std::out_of_range("run " + std::to_string(run) + " has no analysis version " + std::to_string(version));
  json a = rescored(rows[0], run);
  a["points"] =
      points_of(db,
                "SELECT ap.point_id, p.idx AS \"index\", p.params_json, ap.outcome, ap.invalid, ap.calib_json "
                "FROM analysis_points ap JOIN points p ON p.id = ap.point_id WHERE ap.analysis_id = ? "
                "ORDER BY p.idx",
                std::string("SELECT ") + kMetricColumns + " FROM analysis_metrics m WHERE m.analysis_id = ?",
                rows[0]["id"].get<int64_t>());
  return a;
}

}  // namespace rig::rescore
