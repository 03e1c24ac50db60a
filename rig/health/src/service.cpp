#include "rig/health/service.hpp"

#include <boost/asio/post.hpp>

#include "rig/core/time.hpp"
#include "rig/health/judge.hpp"
#include "rig/log/log.hpp"
#include "rig/storage/statement.hpp"

namespace rig::health {

namespace asio = boost::asio;
using nlohmann::json;

namespace {

// What a reader found: the baseline run, both runs' samples judged, or why not.
struct Finding {
  std::optional<int64_t> baseline_run;
  std::optional<Judgement> judgement;
  std::string skipped;       ///< why there is no judgement
  bool is_baseline = false;  ///< the run is the job's first: it becomes the reference
};

std::optional<int64_t> first_run(storage::Db& db, const std::string& job, int64_t run) {
  storage::Statement q(db,
                       "SELECT run_id FROM job_history WHERE job = ? AND kind = 'finished' AND run_id IS NOT NULL "
                       "AND run_id <> ? ORDER BY id LIMIT 1");
  q.bind(1, job).bind(2, run);
  if (!q.step()) return std::nullopt;
  return q.integer(0);
}

Finding find(storage::Db& db, const std::string& job, int64_t run, const Baseline& b) {
  Finding f;
  f.baseline_run = b.run ? b.run : first_run(db, job, run);
  if (!f.baseline_run || *f.baseline_run == run) {  // the job's first run: the reference itself
    f.baseline_run = run;
    f.is_baseline = true;
    return f;
  }
  const Samples base = collect_samples(db, *f.baseline_run), now = collect_samples(db, run);
  if (base.empty()) f.skipped = "baseline run " + std::to_string(*f.baseline_run) + " has no graded point";
  if (now.empty()) f.skipped = "run " + std::to_string(run) + " has no graded point";
  if (f.skipped.empty()) f.judgement = judge(now, base);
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
          LogRow row;
          row.run = run;
          row.job = job;
          row.baseline_run = f->baseline_run;
          row.state = state_.state;
          row.degraded_runs = state_.degraded_runs;
          if (f->is_baseline) {
            row.event = "baseline";
            row.why = "the job's first run: later runs are judged against it";
          } else if (!f->judgement) {
            row.event = "judged";
            row.detail = {{"level", "skipped"}, {"skipped", f->skipped}};
            row.why = f->skipped;
          } else {
            const HealthState n = next_state(state_, *f->judgement, iso_utc_now());
            row.event = "judged";
            row.state = n.state;
            row.degraded_runs = n.degraded_runs;
            row.why = n.why;
            row.detail = f->judgement->to_json();
          }
          store(std::move(row), done);
        });
      });
  if (!queued)
    asio::post(io_, [done] { done({{"event", "judged"}, {"level", "skipped"}, {"why", "reader queue full"}}); });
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
  store(std::move(row), [done](json j) { done(j); });
}

void HealthService::store(LogRow row, std::function<void(json)> done) {
  const std::string at = iso_utc_now();
  auto r = std::make_shared<LogRow>(std::move(row));
  writer_.post([r, bench = bench_, at](storage::Db& db) { insert_log(db, bench, at, *r); },
               [this, &io = io_, r, at, done, alive = std::weak_ptr<int>(alive_)](Status st) {
                 asio::post(io, [this, r, at, st, done, alive] {
                   if (alive.expired()) return;
                   json out = {{"event", r->event},
                               {"state", r->state},
                               {"run", r->run ? json(*r->run) : json()},
                               {"job", r->job},
                               {"why", r->why},
                               {"who", r->who},
                               {"baseline_run", r->baseline_run ? json(*r->baseline_run) : json()},
                               {"level", r->detail.value("level", "")},
                               {"moved", r->detail.value("moved", json::array())}};
                   if (!st) {
                     log::get("rigd")->error("rig health not stored: {}", st.error().what());
                     out["error"] = st.error().what();
                     return done(out);
                   }
                   if (r->state != state_.state) state_.since = at;
                   state_.state = r->state;
                   state_.degraded_runs = r->degraded_runs;
                   state_.why = r->why;
                   log::get("rigd")->info("rig health {} ({} run {}): {}", r->state, r->event, out["run"].dump(),
                                          r->why);
                   emit_(out, r->who.empty() ? "rigd" : r->who);
                   done(out);
                 });
               });
}

}  // namespace rig::health
