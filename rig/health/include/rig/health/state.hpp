#pragma once
// The rig's health as a state machine over judgements (docs/health.md §4), and its rows in
// health_log. good → degraded (a judged metric moved beyond its degrade ratio) → quarantined (one
// beyond its quarantine ratio, or degraded in kDegradedRunsToQuarantine judged runs in a row);
// a good judgement brings a degraded rig back; only a technician clears a quarantined one.
// Pure functions and queries on a connection; any thread.

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/health/judge.hpp"
#include "rig/storage/store.hpp"

namespace rig::health {

inline constexpr int kDegradedRunsToQuarantine = 2;

struct HealthState {
  std::string state = "good";  ///< good, degraded, quarantined
  std::string since;           ///< when it became so (ISO UTC); empty: never judged
  int degraded_runs = 0;
  std::string why;  ///< what moved it there, or who cleared it and why
  nlohmann::json to_json() const;
};

/// The reason a cleared rig shows.
std::string cleared_why(const std::string& who, const std::string& why);
/// The state after `j`, with the reason.
HealthState next_state(const HealthState& cur, const Judgement& j, const std::string& at);

struct LogRow {
  std::string event, state;
  int degraded_runs = 0;
  std::optional<int64_t> run, baseline_run;
  std::string job, who, why;
  nlohmann::json detail = nlohmann::json::object();
};
void insert_log(storage::Db& db, const std::string& bench, const std::string& at, const LogRow& row);
/// The bench's health from its newest row (good when there is none).
HealthState load_state(storage::Db& db, const std::string& bench);
/// Newest first, at most `limit` rows (with the judgement's figures).
nlohmann::json history(storage::Db& db, const std::string& bench, int64_t limit);

}  // namespace rig::health
