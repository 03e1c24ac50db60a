#pragma once
// A job file (the bench's jobs/ directory, or a body over the API): which sweep, when, in which
// time zone, how long it may wait for the rig, its priority, tags, who to tell, and the baseline
// it is judged against.
//
//   {"name": "nightly-demo", "sweep": "demo.json", "when": "0 2 * * *",
//    "time_zone": "Europe/Zurich", "window_h": 6, "priority": 0, "tags": ["nightly"],
//    "notify": [{"webhook": "https://ci.lab/hooks/batrig"}], "baseline": {"run": 12}}
//
// "when" is a cron expression (cron.hpp) or "now" (the job runs only when asked). Unknown
// fields are refused, like the bench's and the sweep's.
// Errors: job_from_json and load_job throw std::runtime_error naming the file and the field.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/jobs/planner.hpp"

namespace rig::jobs {

struct Job {
  JobSpec spec;
  std::string sweep;  ///< a sweep file in the bench's sweeps/ directory
  std::string description;
  std::vector<std::string> tags;
  std::vector<std::string> webhooks;  ///< http(s) URLs that get a JSON summary of each run
  /// What rig health judges the job's runs against (docs/health.md): a run, or the job's own first
  /// finished run; neither: its runs are not judged.
  std::optional<int64_t> baseline_run;
  bool baseline_first = false;
  bool judged() const { return baseline_run || baseline_first; }
  nlohmann::json to_json() const;
};

Job job_from_json(const nlohmann::json& j, const std::string& origin);
Job load_job(const std::string& path);

}  // namespace rig::jobs
