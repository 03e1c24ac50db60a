#pragma once
// The nightly jobs' rows in SQLite (schema v4): each job as rigd last saw it (its spec, where it
// came from, an enable/disable set by a person, the planner's state, the run it has open) and the
// history of every decision and outcome (started, deferred, missed, refused, finished, report,
// notified, enabled, disabled, created, removed, error). These are the functions the runner posts
// to the storage writer and the API runs on a reader thread.
// Threading: the connection's thread. Errors: storage::SqlError (the writer and the API's reader
// jobs turn it into a value).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/jobs/planner.hpp"
#include "rig/storage/store.hpp"

namespace rig::jobs {

struct StoredJob {
  std::string name;
  nlohmann::json spec;          ///< the job's JSON (job_file.hpp)
  std::string source;           ///< the job file's path, or "api"
  std::optional<bool> enabled;  ///< a person's enable/disable; nullopt: the job's own "enabled"
  JobState state;
  std::optional<int64_t> run;  ///< started by the job, its end not yet seen
};

struct HistoryEntry {
  std::string job;
  Instant at;
  std::optional<Instant> due;
  std::string kind;
  std::optional<int64_t> run;
  nlohmann::json detail = nlohmann::json::object();
};

nlohmann::json state_to_json(const JobState& s);
JobState state_from_json(const nlohmann::json& j);

std::vector<StoredJob> load_stored_jobs(storage::Db& db);
void save_job(storage::Db& db, const StoredJob& j, Instant at);
void delete_job(storage::Db& db, const std::string& name);
void add_history(storage::Db& db, const HistoryEntry& e);

/// The newest `limit` history rows of `job` (all jobs when empty), newest first, optionally only
/// those with an id below `before`: [{"id", "job", "at", "due", "kind", "run", "detail"}].
nlohmann::json job_history(storage::Db& db, const std::string& job, int limit, std::optional<int64_t> before);

}  // namespace rig::jobs
