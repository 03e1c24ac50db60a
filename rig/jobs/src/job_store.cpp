#include "rig/jobs/job_store.hpp"

#include "rig/core/time.hpp"
#include "rig/storage/statement.hpp"

namespace rig::jobs {
namespace {

nlohmann::json instant_or_null(const std::optional<Instant>& t) {
  return t ? nlohmann::json(iso_utc(*t)) : nlohmann::json();
}

std::optional<Instant> instant_from(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_string()) return std::nullopt;
  return parse_iso_utc(j[key].get<std::string>());
}

}  // namespace

nlohmann::json state_to_json(const JobState& s) {
  return {{"seen_until", instant_or_null(s.seen_until)},
          {"pending", instant_or_null(s.pending)},
          {"deferral_recorded", s.deferral_recorded}};
}

JobState state_from_json(const nlohmann::json& j) {
  JobState s;
  if (!j.is_object()) return s;
  s.seen_until = instant_from(j, "seen_until");
  s.pending = instant_from(j, "pending");
  s.deferral_recorded = j.value("deferral_recorded", false);
  return s;
}

std::vector<StoredJob> load_stored_jobs(storage::Db& db) {
  std::vector<StoredJob> out;
  storage::Statement q(db, "SELECT name, spec_json, source, enabled, state_json, run_id FROM jobs ORDER BY name");
  while (q.step()) {
    StoredJob j;
    j.name = q.text(0);
    j.spec = nlohmann::json::parse(q.text(1), nullptr, false);
    j.source = q.text(2);
    if (!q.is_null(3)) j.enabled = q.integer(3) != 0;
    j.state = state_from_json(nlohmann::json::parse(q.text(4), nullptr, false));
    if (!q.is_null(5)) j.run = q.integer(5);
    out.push_back(std::move(j));
  }
  return out;
}

void save_job(storage::Db& db, const StoredJob& j, Instant at) {
  storage::Statement q(db,
                       "INSERT INTO jobs(name, spec_json, source, enabled, state_json, run_id, updated_at) "
                       "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7) ON CONFLICT(name) DO UPDATE SET spec_json = ?2, "
                       "source = ?3, enabled = ?4, state_json = ?5, run_id = ?6, updated_at = ?7");
  q.bind(1, j.name).bind(2, j.spec.dump()).bind(3, j.source);
  if (j.enabled) q.bind(4, static_cast<int64_t>(*j.enabled));
  q.bind(5, state_to_json(j.state).dump());
  if (j.run) q.bind(6, *j.run);
  q.bind(7, iso_utc(at));
  q.run();
}

void delete_job(storage::Db& db, const std::string& name) {
  storage::Statement(db, "DELETE FROM jobs WHERE name = ?1").bind(1, name).run();
}

void add_history(storage::Db& db, const HistoryEntry& e) {
  storage::Statement q(db,
                       "INSERT INTO job_history(job, at, due, kind, run_id, detail_json) VALUES (?1,?2,?3,?4,?5,?6)");
  q.bind(1, e.job).bind(2, iso_utc(e.at)).bind(4, e.kind).bind(6, e.detail.dump());
  if (e.due) q.bind(3, iso_utc(*e.due));
  if (e.run) q.bind(5, *e.run);
  q.run();
}

nlohmann::json job_history(storage::Db& db, const std::string& job, int limit, std::optional<int64_t> before) {
  storage::Statement q(db,
                       "SELECT id, job, at, due, kind, run_id, detail_json FROM job_history "
                       "WHERE (?1 = '' OR job = ?1) AND id < ?2 ORDER BY id DESC LIMIT ?3");
  q.bind(1, job).bind(2, before.value_or(INT64_MAX)).bind(3, static_cast<int64_t>(limit));
  nlohmann::json out = nlohmann::json::array();
  while (q.step()) {
    out.push_back({{"id", q.integer(0)},
                   {"job", q.text(1)},
                   {"at", q.text(2)},
                   {"due", q.is_null(3) ? nlohmann::json() : nlohmann::json(q.text(3))},
                   {"kind", q.text(4)},
                   {"run", q.is_null(5) ? nlohmann::json() : nlohmann::json(q.integer(5))},
                   {"detail", nlohmann::json::parse(q.text(6), nullptr, false)}});
  }
  return out;
}

}  // namespace rig::jobs
