#include "rig/health/state.hpp"

#include "rig/storage/statement.hpp"

namespace rig::health {

using nlohmann::json;

json HealthState::to_json() const {
  return {{"state", state},
          {"since", since.empty() ? json() : json(since)},
          {"degraded_runs", degraded_runs},
          {"why", why}};
}

std::string cleared_why(const std::string& who, const std::string& why) {
  return "cleared by " + who + ": " + why;
}

HealthState next_state(const HealthState& cur, const Judgement& j, const std::string& at) {
  HealthState n = cur;
  auto become = [&](const std::string& s, const std::string& why) {
    if (n.state != s) n.since = at;
    n.state = s;
    n.why = why;
  };
  std::string moved;
  for (const auto& m : j.moved) moved += (moved.empty() ? "" : "; ") + m;
  if (j.level == Level::kOk) {
    n.degraded_runs = 0;
    if (cur.state != "quarantined") become("good", "judged good");
    return n;
  }
  n.degraded_runs = cur.degraded_runs + 1;
  if (cur.state == "quarantined") {
    n.why = cur.why;  // stays, with its first reason
  } else if (j.level == Level::kQuarantine) {
    become("quarantined", moved);
  } else if (n.degraded_runs >= kDegradedRunsToQuarantine) {
    become("quarantined", "degraded in " + std::to_string(n.degraded_runs) + " judged runs in a row: " + moved);
  } else {
    become("degraded", moved);
  }
  return n;
}

void insert_log(storage::Db& db, const std::string& bench, const std::string& at, const LogRow& r) {
  storage::Statement q(db,
                       "INSERT INTO health_log(bench_id, at, event, state, degraded_runs, run_id, job, baseline_run, "
                       "detail_json, who, why) VALUES (?,?,?,?,?,?,?,?,?,?,?)");
  q.bind(1, bench).bind(2, at).bind(3, r.event).bind(4, r.state).bind(5, r.degraded_runs);
  q.bind(6, r.run ? storage::SqlValue(*r.run) : storage::SqlValue());
  q.bind(7, r.job).bind(8, r.baseline_run ? storage::SqlValue(*r.baseline_run) : storage::SqlValue());
  q.bind(9, r.detail.dump()).bind(10, r.who).bind(11, r.why).run();
}

HealthState load_state(storage::Db& db, const std::string& bench) {
  HealthState s;
  // The newest row that moved the state (a judgement or a clearing; a baseline or a skipped
  // judgement did not) gives it; "since" is the first of the rows before it with that state.
  storage::Statement q(
      db,
      "SELECT state, degraded_runs, why, at, event, who FROM health_log WHERE bench_id = ? AND (event = 'cleared' "
      "OR (event = 'judged' AND json_extract(detail_json, '$.level') IN ('ok', 'degraded', "
      "'quarantine'))) ORDER BY id DESC");
  q.bind(1, bench);
  if (!q.step()) return s;
  s.state = q.text(0);
  s.degraded_runs = static_cast<int>(q.integer(1));
  s.why = q.text(4) == "cleared" ? cleared_why(q.text(5), q.text(2)) : q.text(2);
  s.since = q.text(3);
  while (q.step() && q.text(0) == s.state) s.since = q.text(3);
  return s;
}

json history(storage::Db& db, const std::string& bench, int64_t limit) {
  json rows = storage::query_rows(db,
                                  "SELECT id, at, event, state, degraded_runs, run_id, job, baseline_run, detail_json, "
                                  "who, why FROM health_log WHERE bench_id = ? ORDER BY id DESC LIMIT ?",
                                  {bench, limit});
  for (auto& r : rows) {
    r["detail"] = storage::json_or_null(r["detail_json"]);
    r.erase("detail_json");
  }
  return rows;
}

}  // namespace rig::health
