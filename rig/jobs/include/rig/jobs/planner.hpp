#pragma once
// The nightly-job planner, sans I/O: given the jobs, what each has done so far (JobState, which
// the caller persists), the time and whether the rig is free, it says what to do now. rigd calls
// it on its clock (injected), so the tests drive days of schedules in microseconds.
//
// Rules (issue 11): one sweep at a time; a job never pre-empts a running sweep or a technician's
// lease. A due time that finds the rig busy is deferred (recorded once) and starts when the rig is
// free, within the job's window; a deferral that outlives its window is missed. After downtime
// (rigd was off at 02:00) the latest due time within the window runs once on start-up; older ones
// are recorded as missed, one line each. Among several waiting jobs the highest priority goes
// first, then the earliest due. A new job's schedule starts at the moment it is first seen: its
// past due times are not missed.
// Pure: any thread, no clock of its own. Errors: none (a bad time zone is refused at load).

#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rig/jobs/cron.hpp"
#include "rig/jobs/schedule.hpp"

namespace rig::jobs {

struct JobSpec {
  std::string name;
  std::optional<Cron> when;  ///< empty: runs only when asked ("when": "now", rigctl job run)
  std::string time_zone = "UTC";
  std::chrono::seconds window{6 * 3600};  ///< how long after its due time a job may still start
  int priority = 0;                       ///< higher first
  bool enabled = true;
};

/// What the planner knows of a job between calls; the caller stores it (SQLite in rigd).
struct JobState {
  std::optional<Instant> seen_until;  ///< due times up to here are handled (started, missed, pending)
  std::optional<Instant> pending;     ///< a due time waiting for the rig
  bool deferral_recorded = false;     ///< the wait for `pending` was reported
  bool operator==(const JobState&) const = default;
};

struct Action {
  enum Kind { kStart, kDefer, kMissed } kind;
  std::string job;
  Instant due;
  std::string why;  ///< for kDefer and kMissed
};

/// One step at `now`. `rig_free`: no sweep runs and no lease is held. At most one kStart.
std::vector<Action> plan(const std::vector<JobSpec>& jobs, std::map<std::string, JobState>& states, Instant now,
                         bool rig_free, const std::string& busy_why = "the rig is busy");

/// When to call plan() again at the latest (the next due time or window end); nullopt: never.
std::optional<Instant> next_wake(const std::vector<JobSpec>& jobs, const std::map<std::string, JobState>& states);

}  // namespace rig::jobs
