#include "rig/jobs/job_runner.hpp"

#include <algorithm>
#include <set>

#include <boost/asio/post.hpp>

#include "rig/core/time.hpp"
#include "rig/log/log.hpp"

namespace rig::jobs {
namespace asio = boost::asio;
namespace fs = std::filesystem;
using std::chrono::seconds;

namespace {

constexpr seconds kMaxSleep{30};  // see the header: clock steps and expired leases are seen within this

nlohmann::json instant_json(const std::optional<Instant>& t) {
  return t ? nlohmann::json(iso_utc(*t)) : nlohmann::json();
}

}  // namespace

JobRunner::JobRunner(asio::io_context& io, storage::Writer& writer, JobHost host, Clock clock, WebhookPolicy webhooks)
    : io_(io),
      writer_(writer),
      host_(std::move(host)),
      clock_(std::move(clock)),
      timer_(std::make_unique<asio::steady_timer>(io)) {
  // The completions below run on other threads (the webhook sender's, the writer's): they capture
  // the io_context itself, never read a member of this runner, which may be gone by then.
  webhooks_ =
      std::make_unique<WebhookSender>(webhooks, [this, &io, alive = std::weak_ptr<int>(alive_)](const Delivery& d) {
        asio::post(io, [this, alive, d] {
          if (alive.expired()) return;
          HistoryEntry h{d.body.value("job", ""), clock_(), std::nullopt, "notified", d.body.value("run", int64_t{0})};
          h.detail = {{"url", d.url}, {"attempts", d.attempts}, {"status", d.status}, {"delivered", d.delivered()}};
          if (!d.delivered()) h.detail["error"] = d.error;
          record(std::move(h));
        });
      });
}

JobRunner::~JobRunner() = default;

std::vector<std::string> JobRunner::load(storage::Db& db, const fs::path& dir) {
  std::vector<std::string> problems;
  std::map<std::string, StoredJob> stored;
  for (auto& s : load_stored_jobs(db)) stored[s.name] = std::move(s);
  auto add_entry = [&](Job job, const std::string& source) {
    StoredJob row;
    if (auto it = stored.find(job.spec.name); it != stored.end()) row = std::move(it->second);
    row.name = job.spec.name;
    row.spec = job.to_json();
    row.source = source;
    if (row.enabled) job.spec.enabled = *row.enabled;
    const std::string name = job.spec.name;
    jobs_[name] = Entry{std::move(job), std::move(row)};
    stored.erase(name);
  };
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& f : fs::directory_iterator(dir, ec))
    if (f.path().extension() == ".json") files.push_back(f.path());
  std::sort(files.begin(), files.end());
  std::set<std::string> unreadable;  // their stored rows (state, open run) are kept for when they read again
  for (const auto& f : files) {
    try {
      Job job = load_job(f.string());
      if (jobs_.count(job.spec.name))
        throw std::runtime_error("another file already defines job '" + job.spec.name + "'");
      add_entry(std::move(job), f.string());
    } catch (const std::exception& e) {
      problems.push_back(f.string() + ": " + e.what());
      unreadable.insert(f.string());
    }
  }
  for (auto& [name, s] : std::map(stored)) {
    if (s.source != "api") continue;
    try {
      add_entry(job_from_json(s.spec, "stored job '" + name + "'"), "api");
    } catch (const std::exception& e) {
      problems.push_back(std::string("stored job '") + name + "': " + e.what());
      unreadable.insert("api");
    }
  }
  for (const auto& [name, s] : stored) {  // a file job whose file is gone
    if (unreadable.count(s.source)) continue;
    writer_.post([name = name](storage::Db& d) { delete_job(d, name); });
    record({name, clock_(), std::nullopt, "removed", s.run, {{"why", "its job file " + s.source + " is gone"}}});
  }
  for (const auto& [name, e] : jobs_) save(e);
  problems_ = problems;
  return problems;
}

void JobRunner::start() {
  log::get("jobs")->info("{} job(s) loaded", jobs_.size());
  tick();
}

void JobRunner::poke() {
  asio::post(io_, [this, alive = std::weak_ptr<int>(alive_)] {
    if (!alive.expired()) tick();
  });
}

void JobRunner::stop() {
  stopped_ = true;
  timer_->cancel();
}

std::map<std::string, JobState> JobRunner::states() const {
  std::map<std::string, JobState> out;
  for (const auto& [name, e] : jobs_) out[name] = e.row.state;
  return out;
}

std::vector<JobSpec> JobRunner::specs() const {
  std::vector<JobSpec> out;
  for (const auto& [name, e] : jobs_) out.push_back(e.job.spec);
  return out;
}

JobRunner::Entry* JobRunner::find(const std::string& name) {
  auto it = jobs_.find(name);
  return it == jobs_.end() ? nullptr : &it->second;
}
const JobRunner::Entry* JobRunner::find(const std::string& name) const {
  auto it = jobs_.find(name);
  return it == jobs_.end() ? nullptr : &it->second;
}

// One planning step: an interrupted job run first (resumed as soon as the rig is free), then
// the planner's actions, each recorded.
void JobRunner::tick() {
  if (stopped_) return;
  const Instant now = clock_();
  std::optional<std::string> busy;
  if (active_) busy = "job '" + *active_ + "' is running";
  if (!busy) busy = host_.busy();
  if (!busy) {
    for (auto& [name, e] : jobs_) {
      if (e.row.run) {
        begin(e, now, e.row.run);
        return arm();
      }
    }
  }
  auto st = states();
  const auto actions = plan(specs(), st, now, !busy, busy.value_or(""));
  for (auto& [name, e] : jobs_) {
    if (st[name] == e.row.state) continue;
    e.row.state = st[name];
    save(e);
  }
  for (const auto& a : actions) act(a);
  arm();
}

void JobRunner::arm() {
  if (stopped_) return;
  const Instant now = clock_();
  seconds delay = kMaxSleep;
  if (const auto wake = next_wake(specs(), states())) delay = std::clamp(*wake - now, seconds(0), kMaxSleep);
  timer_->expires_after(delay);
  timer_->async_wait([this](boost::system::error_code ec) {
    if (!ec) tick();
  });
}

void JobRunner::act(const Action& a) {
  Entry* e = find(a.job);
  if (!e) return;
  switch (a.kind) {
    case Action::kStart:
      begin(*e, a.due, std::nullopt);
      break;
    case Action::kDefer:
      log::get("jobs")->info("job '{}' (due {}) deferred: {}", a.job, iso_utc(a.due), a.why);
      record({a.job, clock_(), a.due, "deferred", std::nullopt, {{"why", a.why}}});
      break;
    case Action::kMissed:
      log::get("jobs")->warn("job '{}' (due {}) missed: {}", a.job, iso_utc(a.due), a.why);
      record({a.job, clock_(), a.due, "missed", std::nullopt, {{"why", a.why}}});
      break;
  }
}

void JobRunner::begin(Entry& e, Instant due, std::optional<int64_t> resume) {
  active_ = e.job.spec.name;
  host_.start(e.job, resume,
              [this, name = e.job.spec.name, due](Result<int64_t> r) { started(name, due, std::move(r)); });
}

void JobRunner::started(const std::string& name, Instant due, Result<int64_t> r) {
  Entry* e = find(name);
  if (!r) {
    active_.reset();
    log::get("jobs")->warn("job '{}' could not start: {}", name, r.error().message);
    record({name, clock_(), due, "refused", std::nullopt, {{"why", r.error().message}}});
    if (e && e->row.run) {  // an interrupted run that cannot be resumed: forget it, or every tick retries
      e->row.run.reset();
      save(*e);
    }
    poke();
    return;
  }
  const bool resumed = e && e->row.run == r.value();
  active_run_ = r.value();
  if (e) {
    e->row.run = r.value();
    save(*e);
  }
  log::get("jobs")->info("job '{}' {} run {}", name, resumed ? "resumed" : "started", r.value());
  record({name, clock_(), due, resumed ? "resumed" : "started", r.value(), nlohmann::json::object()});
}

void JobRunner::run_ended(int64_t run, int exit_code) {
  if (stopped_) return;  // rigd is stopping: the run stays open, resumed at the next start
  if (active_run_ == run && active_) {
    const std::string name = *active_;
    active_.reset();
    active_run_.reset();
    if (Entry* e = find(name)) {
      e->row.run.reset();
      save(*e);
    }
    record({name, clock_(), std::nullopt, "finished", run, {{"exit_code", exit_code}}});
    judge_then_report(name, run, exit_code);
  }
  poke();
}

void JobRunner::judge_then_report(const std::string& name, int64_t run, int exit_code) {
  auto report = [this, name, run, exit_code](nlohmann::json health) {
    host_.report(run, [this, name, run, exit_code, health](nlohmann::json rep) {
      if (!health.is_null()) rep["health"] = health;
      reported(name, run, exit_code, rep);
    });
  };
  const Entry* e = find(name);
  if (!host_.judge || !e || !e->job.judged()) return report(nullptr);
  host_.judge(e->job, run, [this, name, run, report, alive = std::weak_ptr<int>(alive_)](nlohmann::json h) {
    if (alive.expired()) return;
    record({name, clock_(), std::nullopt, "judged", run, h});
    report(h);
  });
}

void JobRunner::reported(const std::string& name, int64_t run, int exit_code, nlohmann::json report) {
  record({name, clock_(), std::nullopt, "report", run, report});
  const Entry* e = find(name);
  if (!e || e->job.webhooks.empty()) return;
  nlohmann::json body = {{"job", name},
                         {"run", run},
                         {"exit_code", exit_code},
                         {"tags", e->job.tags},
                         {"origin", host_.origin},
                         {"at", iso_utc(clock_())}};
  for (const char* k : {"outcome", "summary", "reports", "counts", "error", "health"})
    if (report.contains(k)) body[k] = report[k];
  for (const auto& url : e->job.webhooks) webhooks_->post(url, body);
}

void JobRunner::record(HistoryEntry h) {
  auto entry = std::make_shared<const HistoryEntry>(std::move(h));
  writer_.post([entry](storage::Db& db) { add_history(db, *entry); },
               [this, &io = io_, entry, alive = std::weak_ptr<int>(alive_)](Status st) {
                 if (!st) return;  // the writer logged it; the entry is not in the history
                 asio::post(io, [this, entry, alive] {
                   if (!alive.expired() && host_.on_record) host_.on_record(*entry);
                 });
               });
}

void JobRunner::save(const Entry& e) {
  writer_.post([row = e.row, at = clock_()](storage::Db& db) { save_job(db, row, at); });
}

Status JobRunner::run_now(const std::string& name, const std::string& who) {
  Entry* e = find(name);
  if (!e) return Error{Errc::kNotFound, "no job '" + name + "'"};
  if (!e->job.spec.enabled)
    return Error{Errc::kRejected, "job '" + name + "' is disabled (rigctl job enable " + name + ")"};
  if (active_ == name) return Error{Errc::kRejected, "job '" + name + "' is already running"};
  const Instant now = clock_();
  nlohmann::json detail = {{"who", who}};
  if (e->row.state.pending) detail["replaces_due"] = iso_utc(*e->row.state.pending);  // one run serves both
  if (!e->row.state.seen_until) e->row.state.seen_until = now;
  e->row.state.pending = now;
  e->row.state.deferral_recorded = false;
  save(*e);
  record({name, now, now, "asked", std::nullopt, detail});
  poke();
  return ok_status();
}

Status JobRunner::set_enabled(const std::string& name, bool enabled, const std::string& who) {
  Entry* e = find(name);
  if (!e) return Error{Errc::kNotFound, "no job '" + name + "'"};
  const bool was = e->job.spec.enabled;
  e->row.enabled = enabled;
  e->job.spec.enabled = enabled;
  if (enabled && !was) e->row.state = JobState{clock_(), std::nullopt, false};  // off is not missed
  if (!enabled) e->row.state.pending.reset();
  save(*e);
  record({name, clock_(), std::nullopt, enabled ? "enabled" : "disabled", std::nullopt, {{"who", who}}});
  poke();
  return ok_status();
}

Result<nlohmann::json> JobRunner::add(const nlohmann::json& body, const std::string& who) {
  Job job;
  try {
    job = job_from_json(body, "request body");
  } catch (const std::exception& e) {
    return Error{Errc::kInvalidArgument, e.what()};
  }
  const std::string name = job.spec.name;
  if (find(name)) return Error{Errc::kRejected, "a job named '" + name + "' exists"};
  if (host_.check)
    if (auto st = host_.check(job); !st) return st.error();
  StoredJob row;
  row.name = name;
  row.spec = job.to_json();
  row.source = "api";
  jobs_[name] = Entry{std::move(job), std::move(row)};
  save(jobs_[name]);
  record({name, clock_(), std::nullopt, "created", std::nullopt, {{"who", who}}});
  poke();
  return describe(jobs_[name]);
}

Status JobRunner::remove(const std::string& name, const std::string& who) {
  const Entry* e = find(name);
  if (!e) return Error{Errc::kNotFound, "no job '" + name + "'"};
  if (e->row.source != "api")
    return Error{Errc::kRejected, "job '" + name + "' comes from " + e->row.source + ": remove the file instead"};
  if (active_ == name) return Error{Errc::kRejected, "job '" + name + "' is running; abort its run first"};
  jobs_.erase(name);
  writer_.post([name](storage::Db& db) { delete_job(db, name); });
  record({name, clock_(), std::nullopt, "removed", std::nullopt, {{"who", who}}});
  return ok_status();
}

nlohmann::json JobRunner::describe(const Entry& e) const {
  nlohmann::json j = e.job.to_json();
  j["source"] = e.row.source;
  const Instant now = clock_();
  std::optional<Instant> next;
  if (e.job.spec.when && e.job.spec.enabled) {
    const Instant from = std::max(now, e.row.state.seen_until.value_or(now));
    if (auto f = next_fire(*e.job.spec.when, e.job.spec.time_zone, from); f) next = f.value();
  }
  j["next_due"] = instant_json(next);
  j["pending"] = instant_json(e.row.state.pending);
  j["deferred"] = e.row.state.pending && e.row.state.deferral_recorded;
  j["running"] = active_ == e.job.spec.name;
  j["run"] = e.row.run ? nlohmann::json(*e.row.run) : nlohmann::json();
  return j;
}

nlohmann::json JobRunner::list() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [name, e] : jobs_) out.push_back(describe(e));
  return out;
}

Result<nlohmann::json> JobRunner::get(const std::string& name) const {
  const Entry* e = find(name);
  if (!e) return Error{Errc::kNotFound, "no job '" + name + "'"};
  return describe(*e);
}

}  // namespace rig::jobs
