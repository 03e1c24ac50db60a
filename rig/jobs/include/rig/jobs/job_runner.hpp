#pragma once
// rigd's job runner: the jobs of the bench's jobs/ directory and those created over the API, the
// planner (planner.hpp) on a timer of the io_context, their state and history in SQLite
// (job_store.hpp), and what follows a job's run: rig health's judgement (when the job names a
// baseline), its reports, then a webhook per target.
//
// The clock is injected (rigd: the system clock, shifted by POST /api/v1/debug/clock under
// --debug-hooks), so tests drive schedules without waiting for wall time. The timer wakes at the
// planner's next_wake but at least every 30 s, so a clock step, a lease that ran out or a job
// file's due time is noticed within that; poke() re-plans at once (a run ended, a lease was
// released, the clock was set).
//
// A job's run is the rig's like any other: one sweep at a time, never pre-empted. Its run id is
// stored with the job, so after a restart (or kill -9) the runner resumes that run before
// anything else (Host::start with resume), as rigd --resume does.
//
// Threading: I/O thread only. SQLite: loaded once by load() on the caller's connection, written
// through the storage writer. Webhooks go out on their own worker thread (WebhookSender); their
// outcomes come back here and are recorded.
// Errors: commands return kInvalidArgument (a bad job: HTTP 400), kNotFound (no such job: 404),
// kRejected (not now: 409); a job that cannot start (its sweep file is gone or does not plan) is
// recorded as "refused" in its history with the reason and tried again at its next due time.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include "rig/core/result.hpp"
#include "rig/jobs/job_file.hpp"
#include "rig/jobs/job_store.hpp"
#include "rig/jobs/webhook.hpp"
#include "rig/storage/store.hpp"

namespace rig::jobs {

/// What the runner needs of the rig (rigd wires these to its Daemon and API).
struct JobHost {
  /// Why the rig cannot take a job now (a sweep runs, a lease is held), or nullopt when free.
  std::function<std::optional<std::string>()> busy;
  /// Starts the job's sweep (resuming `resume_run` when given); `done` with the run id, or the
  /// reason it could not start. `done` runs on the I/O thread.
  std::function<void(const Job& job, std::optional<int64_t> resume_run, std::function<void(Result<int64_t>)> done)>
      start;
  /// Whether a job created over the API can run here (its sweep file exists and plans); optional.
  std::function<Status(const Job& job)> check;
  /// After a job's run ended: write its reports and return {"outcome", "summary", "reports": {…}}
  /// (or {"error"}) to `done` on the I/O thread.
  std::function<void(int64_t run, std::function<void(nlohmann::json)> done)> report;
  /// After a judged job's run (Job::judged), before its reports: rig health's judgement of it
  /// against the job's baseline, to `done` on the I/O thread (recorded as "judged", and in the
  /// report and webhook as "health"); optional.
  std::function<void(const Job& job, int64_t run, std::function<void(nlohmann::json)> done)> judge;
  /// Each history entry once it is committed (rigd: an event "job" on the event stream); optional.
  std::function<void(const HistoryEntry& entry)> on_record;
  /// Where this rig's job summaries say they come from ({"bench", "url"}).
  nlohmann::json origin = nlohmann::json::object();
};

class JobRunner {
 public:
  using Clock = std::function<Instant()>;
  JobRunner(boost::asio::io_context& io, storage::Writer& writer, JobHost host, Clock clock,
            WebhookPolicy webhooks = {});
  ~JobRunner();

  /// Reads the stored jobs and state from `db`, then the job files in `dir` (*.json; a missing
  /// dir has none). A file's job replaces a stored one of the same name (its state kept); a stored
  /// file job whose file is gone is dropped. Returns one line per file that could not be read
  /// (those jobs are left out; the rest load).
  std::vector<std::string> load(storage::Db& db, const std::filesystem::path& dir);
  /// First plan: an interrupted job run is resumed, missed due times are recorded or run once.
  void start();
  /// Plans again now.
  void poke();
  void stop();

  /// Asks for a run of `name` now (it waits for the rig within its window, like a due time).
  Status run_now(const std::string& name, const std::string& who);
  Status set_enabled(const std::string& name, bool enabled, const std::string& who);
  /// A job from an API body; kRejected when a job of that name exists.
  Result<nlohmann::json> add(const nlohmann::json& body, const std::string& who);
  /// Removes a job created over the API (a file's job is removed by deleting its file).
  Status remove(const std::string& name, const std::string& who);
  /// Every run's end (rigd's on_run_end): a job's run is finished, reported and notified.
  void run_ended(int64_t run, int exit_code);

  /// [{"name", "sweep", "when", ..., "source", "enabled", "next_due", "pending", "run"}], by name.
  nlohmann::json list() const;
  Result<nlohmann::json> get(const std::string& name) const;
  /// The job files load() could not read, one line each.
  const std::vector<std::string>& problems() const { return problems_; }
  /// The job clock's now (what the planner uses).
  Instant now() const { return clock_(); }

 private:
  struct Entry {
    Job job;
    StoredJob row;
  };
  void tick();
  void arm();
  void act(const Action& a);
  void begin(Entry& e, Instant due, std::optional<int64_t> resume);
  void started(const std::string& name, Instant due, Result<int64_t> r);
  void judge_then_report(const std::string& name, int64_t run, int exit_code);
  void reported(const std::string& name, int64_t run, int exit_code, nlohmann::json report);
  void record(HistoryEntry h);
  void save(const Entry& e);
  nlohmann::json describe(const Entry& e) const;
  std::vector<JobSpec> specs() const;
  std::map<std::string, JobState> states() const;
  Entry* find(const std::string& name);
  const Entry* find(const std::string& name) const;

  boost::asio::io_context& io_;
  storage::Writer& writer_;
  JobHost host_;
  Clock clock_;
  std::map<std::string, Entry> jobs_;
  std::vector<std::string> problems_;
  std::optional<std::string> active_;  ///< the job whose run is starting or running
  std::optional<int64_t> active_run_;
  std::unique_ptr<boost::asio::steady_timer> timer_;
  std::unique_ptr<WebhookSender> webhooks_;
  bool stopped_ = false;
  /// Completions from the writer and webhook threads run only while this runner lives.
  std::shared_ptr<int> alive_ = std::make_shared<int>(0);
};

}  // namespace rig::jobs
