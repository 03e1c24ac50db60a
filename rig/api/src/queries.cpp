#include "rig/api/queries.hpp"

#include <cmath>
#include <map>

#include "query_params.hpp"
#include "rig/storage/run_writer.hpp"

namespace rig::api {

nlohmann::json list_runs(storage::Db& db, const Query& q) {
  only(q, {"sweep", "bench", "status", "outcome", "surface", "height", "from", "to", "q", "limit", "cursor"});
  std::string where = "1=1";
  std::vector<storage::SqlValue> args;
  for (const char* k : {"sweep", "bench", "status", "outcome"}) {
    auto it = q.find(k);
    if (it == q.end()) continue;
    const std::string col = std::string(k) == "sweep" ? "sweep_name" : std::string(k) == "bench" ? "bench_id" : k;
    where += " AND " + col + " = ?";
    args.push_back(it->second);
  }
  if (auto it = q.find("status"); it != q.end()) {
    static const std::set<std::string> ok = {"running", "paused", "finished", "aborted"};
    if (!ok.count(it->second))
      throw ApiError(400, "'status' must be one of running, paused, finished, aborted", "status");
  }
  if (auto it = q.find("surface"); it != q.end()) {
    where +=
        " AND EXISTS (SELECT 1 FROM points p WHERE p.run_id = runs.id AND "
        "json_extract(p.params_json, '$.surface') = ?)";
    args.push_back(it->second);
  }
  if (auto it = q.find("height"); it != q.end()) {
    where +=
        " AND EXISTS (SELECT 1 FROM points p WHERE p.run_id = runs.id AND "
        "abs(json_extract(p.params_json, '$.height_m') - ?) <= 0.005)";
    args.push_back(to_num("height", it->second));
  }
  for (const char* k : {"from", "to"}) {
    auto it = q.find(k);
    if (it == q.end()) continue;
    if (!is_iso_date(it->second))
      throw ApiError(400, "'" + std::string(k) + "' must be an ISO date (2026-12-01 or 2026-12-01T10:00:00Z)", k);
    std::string v = it->second;
    if (std::string(k) == "to" && v.size() == 10) v += "T99";  // a whole day, inclusive
    where += std::string(" AND created_at ") + (std::string(k) == "from" ? ">= ?" : "<= ?");
    args.push_back(v);
  }
  if (auto it = q.find("q"); it != q.end()) {
    std::string pat;
    for (char c : it->second) {
      if (c == '%' || c == '_' || c == '\\') pat += '\\';
      pat += c;
    }
    pat = "%" + pat + "%";
    where += " AND (";
    for (const char* col : {"sweep_name", "bench_id", "sweep_json", "config_json", "provenance_json"}) {
      where += std::string(col) + " LIKE ? ESCAPE '\\'" + (std::string(col) == "provenance_json" ? ")" : " OR ");
      args.push_back(pat);
    }
  }
  const int64_t limit = to_int(q, "limit", 50, 1, 500);
  if (q.count("cursor")) {
    where += " AND id < ?";
    args.push_back(to_int(q, "cursor", 0, 1, INT64_MAX));
  }
  args.push_back(limit + 1);
  auto list = storage::query_rows(
      db,
      "SELECT id, created_at, finished_at, sweep_name, bench_id, status, outcome, resumed, "
      "(SELECT count(*) FROM points p WHERE p.run_id = runs.id AND p.status = 'done') AS points_done, "
      "(SELECT count(*) FROM points p WHERE p.run_id = runs.id AND p.status = 'failed') AS points_failed, "
      "(SELECT count(*) FROM points p WHERE p.run_id = runs.id AND p.status = 'invalid') AS points_invalid, "
      "(SELECT json_group_array(DISTINCT json_extract(p.params_json, '$.surface')) FROM points p "
      " WHERE p.run_id = runs.id) AS surfaces "
      "FROM runs WHERE " +
          where + " ORDER BY id DESC LIMIT ?",
      args);
  nlohmann::json out;
  out["next_cursor"] = nullptr;
  if (static_cast<int64_t>(list.size()) > limit) {
    list.erase(list.end() - 1);
    out["next_cursor"] = std::to_string(list.back()["id"].get<int64_t>());
  }
  for (auto& r : list) r["surfaces"] = storage::json_or_null(r["surfaces"]);
  out["runs"] = std::move(list);
  return out;
}

nlohmann::json get_run(storage::Db& db, int64_t run) {
  auto out = run_row(db, run);
  auto points = storage::query_rows(
      db,
      "SELECT id, idx, params_json, status, outcome, reason, started_at, finished_at, calib_json FROM points "
      "WHERE run_id = ? ORDER BY idx",
      {run});
  std::map<int64_t, std::size_t> by_id;
  for (std::size_t i = 0; i < points.size(); ++i) {
    auto& p = points[i];
    p["params"] = storage::json_or_null(p["params_json"]);
    p.erase("params_json");
    p["calibration"] = storage::json_or_null(p["calib_json"]);  // offsets measured on the static lead or applied
    p.erase("calib_json");
    p["metrics"] = nlohmann::json::object();
    p["alignment"] = nlohmann::json::object();
    by_id[p["id"].get<int64_t>()] = i;
  }
  // Per-point child rows (metrics by method, alignment by device) under points[i][field][key].
  auto attach = [&](const std::string& sql, const char* field, const char* key) {
    for (auto& row : storage::query_rows(db, sql, {run})) {
      const int64_t pid = row["point_id"];
      const std::string k = row[key];
      row.erase("point_id");
      row.erase(key);
      points[by_id[pid]][field][k] = std::move(row);
    }
  };
  attach(
      "SELECT m.point_id, m.method, m.n, m.rejected, m.mse, m.rmse, m.bias, m.std, m.mse_all, m.mse_zero_shift, "
      "m.shift_s, m.verdict "
      "FROM metrics m JOIN points p ON p.id = m.point_id WHERE p.run_id = ?",
      "metrics", "method");
  attach(
      "SELECT a.point_id, a.device, a.offset_s, a.drift_ppm, a.residual_rms_s, a.n, a.poor FROM alignment a "
      "JOIN points p ON p.id = a.point_id WHERE p.run_id = ?",
      "alignment", "device");
  // The paper's table: the one definition rigd's console and events use too.
  nlohmann::json summary = storage::run_summary(db, run);
  out["points"] = std::move(points);
  out["summary"] = std::move(summary);
  return out;
}

nlohmann::json run_events(storage::Db& db, int64_t run, const Query& q) {
  only(q, {"after_id", "limit"});
  run_row(db, run);  // 404 for an unknown run
  const int64_t after = to_int(q, "after_id", 0, 0, INT64_MAX), limit = to_int(q, "limit", 500, 1, 5000);
  auto ev = storage::query_rows(
      db, "SELECT id, at, kind, who, detail_json FROM events WHERE run_id = ? AND id > ? ORDER BY id LIMIT ?",
      {run, after, limit});
  for (auto& e : ev) {
    e["detail"] = storage::json_or_null(e["detail_json"]);
    e.erase("detail_json");
  }
  return {{"run", run}, {"events", ev}};
}

}  // namespace rig::api
