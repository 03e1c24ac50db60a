#include "rig/calibration/store.hpp"

#include <stdexcept>

#include "rig/calibration/record.hpp"
#include "rig/core/time.hpp"
#include "rig/storage/statement.hpp"

namespace rig::calibration {

using nlohmann::json;

json insert_record(storage::Db& db, json record) {
  record.erase("id");
  record["hash"] = record_hash(record);
  storage::Statement q(
      db, "INSERT INTO calibrations(bench_id, created_at, source_run, record_json, hash) VALUES (?,?,?,?,?)");
  q.bind(1, record.value("bench", "")).bind(2, record.value("created_at", iso_utc_now())).bind(4, record.dump());
  q.bind(5, record["hash"].get<std::string>());
  if (record.contains("source_run") && record["source_run"].is_number()) q.bind(3, record["source_run"].get<int64_t>());
  q.run();
  record["id"] = db.last_insert_id();
  return record;
}

json get_record(storage::Db& db, int64_t id) {
  storage::Statement q(db,
                       "SELECT record_json, hash, active, activated_at, activated_by FROM calibrations WHERE id = ?");
  q.bind(1, id);
  if (!q.step()) throw std::out_of_range("no calibration " + std::to_string(id));
  json r = json::parse(q.text(0));
  r["id"] = id;
  r["hash"] = q.text(1);
  r["active"] = q.integer(2) != 0;
  r["activated_at"] = q.is_null(3) ? json() : json(q.text(3));
  r["activated_by"] = q.is_null(4) ? json() : json(q.text(4));
  return r;
}

void activate(storage::Db& db, const std::string& bench, int64_t id, const std::string& who, const std::string& why) {
  const json r = get_record(db, id);
  if (r.value("bench", "") != bench)
    throw std::out_of_range("calibration " + std::to_string(id) + " belongs to bench '" + r.value("bench", "") +
                            "', not '" + bench + "'");
  const std::string now = iso_utc_now();
  storage::Statement(db, "UPDATE calibrations SET active = 0 WHERE bench_id = ? AND active = 1").bind(1, bench).run();
  storage::Statement(db, "UPDATE calibrations SET active = 1, activated_at = ?, activated_by = ? WHERE id = ?")
      .bind(1, now)
      .bind(2, who)
      .bind(3, id)
      .run();
  storage::Statement(db, "INSERT INTO calibration_log(bench_id, calibration_id, at, who, why) VALUES (?,?,?,?,?)")
      .bind(1, bench)
      .bind(2, id)
      .bind(3, now)
      .bind(4, who)
      .bind(5, why)
      .run();
}

std::optional<json> active_record(storage::Db& db, const std::string& bench) {
  storage::Statement q(db, "SELECT id FROM calibrations WHERE bench_id = ? AND active = 1");
  q.bind(1, bench);
  if (!q.step()) return std::nullopt;
  return get_record(db, q.integer(0));
}

json list_records(storage::Db& db, const std::string& bench) {
  json out = {{"calibrations", json::array()}, {"log", json::array()}};
  storage::Statement q(db, "SELECT id FROM calibrations WHERE bench_id = ? ORDER BY id DESC LIMIT 200");
  q.bind(1, bench);
  std::vector<int64_t> ids;
  while (q.step()) ids.push_back(q.integer(0));
  for (const int64_t id : ids) {
    const json r = get_record(db, id);
    json row = {{"id", id},
                {"created_at", r.value("created_at", "")},
                {"source_run", r.value("source_run", json())},
                {"hash", r["hash"]},
                {"active", r["active"]},
                {"activated_at", r["activated_at"]},
                {"activated_by", r["activated_by"]}};
    const json& v = r.value("values", json::object());
    for (const char* k : {"velocity_scale", "baseline_m", "kit_clock_drift_ppm"})
      if (v.contains(k)) row[k] = v[k]["value"];
    if (v.contains("phase_sign")) row["phase_sign"] = v["phase_sign"]["value"];
    out["calibrations"].push_back(row);
  }
  storage::Statement l(db,
                       "SELECT calibration_id, at, who, why FROM calibration_log WHERE bench_id = ? ORDER BY id DESC "
                       "LIMIT 100");
  l.bind(1, bench);
  while (l.step())
    out["log"].push_back({{"calibration", l.integer(0)}, {"at", l.text(1)}, {"who", l.text(2)}, {"why", l.text(3)}});
  return out;
}

}  // namespace rig::calibration
