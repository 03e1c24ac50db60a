#include "rig/health/service.hpp"

#include <algorithm>

#include <boost/asio/post.hpp>

#include "rig/core/time.hpp"
#include "rig/health/judge.hpp"
#include "rig/log/log.hpp"
#include "rig/storage/statement.hpp"

namespace rig::health {

namespace asio = boost::asio;
using nlohmann::json;

// What a reader found: the baseline run, both runs' samples judged, or why not.
struct Finding {
  std::optional<int64_t> baseline_run;
  std::optional<Judgement> judgement;
  std::string skipped;       ///< why there is no judgement
  bool is_baseline = false;  ///< the job's first run with graded points: it becomes the reference
};

namespace {

// The job's own reference: the run its first "baseline" row names (an aborted or empty first run
// never became one).
std::optional<int64_t> first_baseline(storage::Db& db, const std::string& job) {
  storage::Statement q(db, "SELECT run_id FROM health_log WHERE job = ? AND event = 'baseline' ORDER BY id LIMIT 1");
  q.bind(1, job);
  if (!q.step() || q.is_null(0)) return std::nullopt;
  return q.integer(0);
}

Finding find(storage::Db& db, const std::string& job, int64_t run, const Baseline& b) {
  Finding f;
  f.baseline_run = b.run ? b.run : first_baseline(db, job);
  const Samples now = collect_samples(db, run);
  const std::string this_run = "run " + std::to_string(run);
  if (!f.baseline_run || *f.baseline_run == run) {
    if (now.empty()) {
      f.skipped = this_run + " has no graded point: the job's next run becomes its baseline";
    } else {
      f.baseline_run = run;
      f.is_baseline = true;
    }
    return f;
  }
  const Samples base = collect_samples(db, *f.baseline_run);
  if (base.empty()) f.skipped = "baseline run " + std::to_string(*f.baseline_run) + " has no graded point";
  if (now.empty()) f.skipped = this_run + " has no graded point";
  if (!f.skipped.empty()) return f;
  Judgement j = judge(now, base);
  const bool any = std::any_of(j.metrics.begin(), j.metrics.end(), [](const MetricJudgement& m) { return m.judged; });
  if (!any) {
    f.skipped = this_run + " and baseline run " + std::to_string(*f.baseline_run) +
                " share no graded cell (method, surface, height)";
    return f;
  }
  f.judgement = std::move(j);
  return f;
}

}  // namespace

HealthService::HealthService(asio::io_context& io, storage::Writer& writer, storage::ReaderPool& readers,
                             std::string bench, Emit emit)
    : io_(io), writer_(writer), readers_(readers), bench_(std::move(bench)), emit_(std::move(emit)) {}

HealthService::~HealthService() = default;

void HealthService::load(storage::Db& db) {
  state_ = load_state(db, bench_);
}

std::optional<std::string> HealthService::refuses(bool calibration_sweep) const {
  if (state_.state != "quarantined" || calibration_sweep) return std::nullopt;
  return "the rig is quarantined since " + state_.since + " (" + state_.why +
         "): only calibration sweeps run until a technician clears it (rigctl health clear --why ...)";
}

void HealthService::judge(const std::string& job, int64_t run, const Baseline& b, std::function<void(json)> done) {
  const bool queued =
      readers_.post([&io = io_, job, run, b, done, this, alive = std::weak_ptr<int>(alive_)](storage::Db& db) {
        auto f = std::make_shared<Finding>();
        try {
          *f = find(db, job, run, b);
        } catch (const std::exception& e) {
          f->skipped = e.what();
        }
        asio::post(io, [this, f, job, run, done, alive] {
          if (alive.expired()) return;
          store(judged_row(*f, job, run), [done](Result<json> r) {
            done(r ? r.value() : json{{"error", r.error().what()}});
          });
        });
      });
  if (!queued) {
    Finding f;
    f.skipped = "the query queue was full: not judged";
    store(judged_row(f, job, run), [done](Result<json> r) { done(r ? r.value() : json{{"error", r.error().what()}}); });
  }
}

// The row for a finding; a judgement moves the state at once (on the I/O thread, so a clearing
// and a judgement never work from the same old state), a baseline or a skip leaves it.
LogRow HealthService::judged_row(const Finding& f, const std::string& job, int64_t run) {
  LogRow row;
  row.run = run;
  row.job = job;
  row.baseline_run = f.baseline_run;
  row.event = f.is_baseline ? "baseline" : "judged";
  row.why = f.is_baseline ? "the job's first run with graded points: later runs are judged against it" : f.skipped;
  if (!f.is_baseline && !f.judgement) row.detail = {{"level", "skipped"}, {"skipped", f.skipped}};
  if (f.judgement) {
    state_ = next_state(state_, *f.judgement, iso_utc_now());
    row.why = state_.why;
    row.detail = f.judgement->to_json();
  }
  row.state = state_.state;
  row.degraded_runs = state_.degraded_runs;
  return row;
}

void HealthService::clear(const std::string& who, const std::string& why, std::function<void(Result<json>)> done) {
  if (state_.state == "good") return done(Error{Errc::kRejected, "the rig is good: nothing to clear"});
  if (why.empty()) return done(Error{Errc::kInvalidArgument, "say why the rig is cleared ('why')"});
  LogRow row;
  row.event = "cleared";
  row.state = "good";
  row.who = who;
  row.why = why;
  row.detail = {{"was", state_.to_json()}};
  state_ = HealthState{"good", iso_utc_now(), 0, cleared_why(who, why)};
  store(std::move(row), std::move(done));
}

void HealthService::store(LogRow row, std::function<void(Result<json>)> done) {
  const std::string at = iso_utc_now();
  auto r = std::make_shared<LogRow>(std::move(row));
  writer_.post([r, bench = bench_, at](storage::Db& db) { insert_log(db, bench, at, *r); },
               [this, &io = io_, r, done, alive = std::weak_ptr<int>(alive_)](Status st) {
                 asio::post(io, [this, r, st, done, alive] {
                   if (alive.expired()) return;
                   if (!st) {
                     log::get("rigd")->error("rig health not stored ({} run {}): {}", r->event,
                                             r->run ? std::to_string(*r->run) : "-", st.error().what());
                     return done(Error{Errc::kPermanent, "rig health not stored: " + st.error().what()});
                   }
                   const json out = {{"event", r->event},
                                     {"state", r->state},
                                     {"run", r->run ? json(*r->run) : json()},
                                     {"job", r->job},
                                     {"why", r->why},
                                     {"who", r->who},
                                     {"baseline_run", r->baseline_run ? json(*r->baseline_run) : json()},
                                     {"level", r->detail.value("level", "")},
                                     {"moved", r->detail.value("moved", json::array())}};
                   log::get("rigd")->info("rig health {} ({} run {}): {}", r->state, r->event, out["run"].dump(),
                                          r->why);
                   emit_(out, r->who.empty() ? "rigd" : r->who);
                   done(out);
                 });
               });
}

}  // namespace rig::health
