#include "rig/daemon/sweep_runner.hpp"

#include <cmath>
#include <set>

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/post.hpp>

#include "rig/calibration/record.hpp"
#include "rig/core/await.hpp"
#include "rig/daemon/offload.hpp"
#include "rig/version.hpp"
#include "sweep_run.hpp"

namespace rig::daemon {
namespace asio = boost::asio;

namespace {

double pair_rate(const analysis::PointRecording& rec) {
  if (rec.pulses.size() <= 2) return 0;
  return 0.5 * static_cast<double>(rec.pulses.size() - 1) /
         (static_cast<double>(rec.pulses.back().time_us - rec.pulses.front().time_us) * 1e-6);
}

}  // namespace

SweepRunner::SweepRunner(asio::io_context& io, const sweep::Bench& bench, DeviceSet& devices, storage::RunWriter& store,
                         EventBus& bus, DaemonCounters& counters, LoopMonitor& loop, SimLauncher* sim)
    : io_(io), bench_(bench), dev_(devices), store_(store), bus_(bus), counters_(counters), loop_(loop), sim_(sim) {
  height_ = bench_.stand.height_at_z_min_m;
  wake_ = std::make_unique<asio::steady_timer>(io);
}

SweepRunner::~SweepRunner() {
  workers_.join();
}

// ---------------------------------------------------------------------------------------------
// Commands

nlohmann::json SweepRunner::dry_run(const sweep::Sweep& sw) const {
  return sweep::plan(sw, bench_, surface_, height_).to_json();
}

void SweepRunner::submit(sweep::Sweep sw, SubmitOptions opt, std::function<void(Result<nlohmann::json>)> done) {
  if (running_) {
    done(Error{Errc::kRejected, "a sweep is running (run " + std::to_string(run_ ? run_->id : 0) +
                                    "); abort it or wait for it to finish"});
    return;
  }
  auto run = std::make_shared<Run>();
  run->plan = sweep::plan(sw, bench_, surface_, height_);
  if (!run->plan.ok()) {
    std::string all;
    for (const auto& p : run->plan.problems) all += (all.empty() ? "" : "; ") + p;
    done(Error{Errc::kInvalidArgument, "the sweep cannot run on this bench: " + all});
    return;
  }
  if (!bench_.simulated) opt.sim_operator = false;
  run->sweep = std::move(sw);
  run->opt = opt;
  running_ = true;
  abort_ = paused_ = false;
  state_ = "starting";
  run_ = run;
  nlohmann::json prov = {{"batrig", kVersion},
                         {"bench", bench_.id},
                         {"sensor_model", bench_.kit.sensor_model},
                         {"baseline_m", bench_.kit.baseline_m},
                         {"phase_sign", bench_.kit.phase_sign},
                         {"sweep_kind", run->sweep.kind}};
  if (calibration_ && !run->sweep.is_calibration()) {
    run->calibration = calibration_;
    prov["calibration"] = {{"id", (*calibration_)["id"]},
                           {"hash", (*calibration_)["hash"]},
                           {"source_run", calibration_->value("source_run", nlohmann::json())},
                           {"applies",
                            {{"paper", {"phi0_paper_rad"}},
                             {"batrig", {"phi0_batrig_rad", "phase_sign", "baseline_m"}},
                             {"batrig_raw", {"phi0_batrig_rad", "phase_sign", "baseline_m"}},
                             {"flow", nlohmann::json::array()},
                             {"onboard", nlohmann::json::array()}}}};
  }
  // The run row is created by the writer thread (SQLite's one writer); the sweep starts when it exists.
  store_.open_run(run->sweep, bench_, prov, run->opt.resume, [this, run, done](Result<storage::RunInfo> info) {
    asio::post(io_, [this, run, info, done]() {
      if (!info) {
        running_ = false;
        state_ = "idle";
        done(info.error());
        return;
      }
      run->id = info->id;
      if (info->resumed) run->calibration = info->calibration;  // what it started with, not today's
      run->done.insert(info->done.begin(), info->done.end());
      // Points committed before a crash still count towards the run's exit code.
      run->points_failed = info->failed;
      run->points_invalid = info->invalid;
      if (info->invalid > 0 || info->not_passed > 0) run->exit_code = 1;
      ++counters_.runs_started;
      bus_.set_run(run->id);
      bus_.emit("state", {{"event", info->resumed ? "resumed" : "started"},
                          {"run", run->id},
                          {"sweep", run->sweep.name},
                          {"points", run->plan.order.size()},
                          {"already_done", info->done.size()},
                          {"who", run->opt.who}});
      done(nlohmann::json{{"run", run->id},
                          {"resumed", info->resumed},
                          {"points", run->plan.order.size()},
                          {"already_done", info->done.size()},
                          {"duration_s", run->plan.duration_s}});
      asio::co_spawn(io_, run_sweep(run), [this, run](std::exception_ptr e) { ended_by_exception(run, e); });
    });
  });
}

Status SweepRunner::pause(const std::string& who) {
  if (!running_) return Error{Errc::kRejected, "no sweep is running"};
  paused_ = true;
  bus_.emit("command", {{"cmd", "pause"}}, who);
  return ok_status();
}

Status SweepRunner::resume(const std::string& who) {
  if (!running_) return Error{Errc::kRejected, "no sweep is running"};
  paused_ = false;
  wake_->cancel();
  bus_.emit("command", {{"cmd", "resume"}}, who);
  return ok_status();
}

Status SweepRunner::abort(const std::string& who) {
  if (!running_) return Error{Errc::kRejected, "no sweep is running"};
  bus_.emit("command", {{"cmd", "abort"}}, who);
  return ok_status();
}

Status SweepRunner::confirm(const std::string& who) {
  if (!run_ || run_->prompt.empty()) return Error{Errc::kRejected, "no changeover is waiting for confirmation"};
  if (who.empty()) return Error{Errc::kInvalidArgument, "field 'who' (the operator's name) is required"};
  confirmed_by_ = who;
  wake_->cancel();
  return ok_status();
}

void SweepRunner::stop() {
  abort_ = running_;
  wake_->cancel();
}

// Remaining time: the plan's estimate for the points not yet done, the current one included.
double SweepRunner::eta_s(const Run& r) const {
  double eta = 0;
  for (std::size_t i = r.current; i < r.plan.point_duration_s.size(); ++i) {
    if (!r.done.count(r.plan.order[i].index)) eta += r.plan.point_duration_s[i];
  }
  return eta;
}

nlohmann::json SweepRunner::status() const {
  nlohmann::json st = {{"state", state_}, {"surface", surface_}, {"height_m", height_}};
  if (!run_) return st;
  const Run& r = *run_;
  nlohmann::json run = {{"id", r.id},
                        {"sweep", r.sweep.name},
                        {"points", r.plan.order.size()},
                        {"current", r.current},
                        {"done", r.points_done},
                        {"failed", r.points_failed},
                        {"invalid", r.points_invalid},
                        {"prompt", r.prompt},
                        {"running", running_}};
  run["eta_s"] = running_ ? eta_s(r) : 0.0;
  run["elapsed_s"] = (running_ || r.ended_s == 0 ? steady_now_s() : r.ended_s) - r.started_s;
  if (r.current < r.plan.order.size()) run["point"] = r.plan.order[r.current].to_json();
  st["run"] = run;
  return st;
}

// ---------------------------------------------------------------------------------------------
// The sweep

asio::awaitable<void> SweepRunner::wait_for_wake() {
  wake_->expires_at(asio::steady_timer::time_point::max());
  boost::system::error_code ec;
  co_await wake_->async_wait(asio::redirect_error(asio::use_awaitable, ec));
}

// The simulator's hands do the change (after the operator's confirmation, if any). Its control
// socket is a blocking call: it runs on the worker, not on the I/O thread.
asio::awaitable<Status> SweepRunner::sim_hands(const sweep::PointSpec& p) {
  const std::string ctl = sim_->ready()["control"];
  std::vector<nlohmann::json> requests;
  if (p.surface != surface_) requests.push_back({{"cmd", "surface"}, {"name", p.surface}});
  if (!bench_.stand.has_z && std::abs(p.height_m - height_) > 1e-6)
    requests.push_back({{"cmd", "height"}, {"value", p.height_m}});
  // Named, not a temporary in the co_await: GCC 12 destroys such temporaries with non-trivial
  // captures twice.
  auto job = [ctl, requests]() -> Status {
    for (const auto& rq : requests)
      if (auto s = sim_control(ctl, rq); !s) return s;
    return ok_status();
  };
  auto done = offload(workers_, std::move(job));
  co_return co_await std::move(done);
}

// The simulated devices' lag figures (rig-sim's control "status"); null for a real bench or when
// the simulator cannot be asked (then the point is not judged on it, and a fault says why).
asio::awaitable<nlohmann::json> SweepRunner::sim_lag() {
  if (!sim_) co_return nlohmann::json();
  const std::string ctl = sim_->ready().value("control", "");
  auto job = [ctl]() -> Result<nlohmann::json> { return sim_query(ctl, {{"cmd", "status"}}); };
  auto asked = offload(workers_, std::move(job));
  auto got = co_await std::move(asked);
  if (!got) {
    bus_.emit("fault", {{"error", got.error().what()}});
    co_return nlohmann::json();
  }
  co_return *got;
}

asio::awaitable<Status> SweepRunner::changeover(Run& run, const sweep::Changeover& c, const sweep::PointSpec& p) {
  bus_.emit("changeover", {{"actions", c.actions}, {"point", p.index}}, "rigd", false);
  if (!(bench_.simulated && run.opt.sim_operator)) {
    run.prompt = c.actions;
    confirmed_by_.reset();
    state_ = "waiting_for_operator";
    bus_.emit("prompt", {{"actions", c.actions}, {"point", p.index}, {"run", run.id}}, "rigd");
    while (!confirmed_by_ && !abort_) co_await wait_for_wake();
    run.prompt.clear();
    state_ = "running";
    if (abort_) co_return Error{Errc::kCancelled, "aborted while waiting for the operator"};
  }
  if (bench_.simulated) {
    if (auto s = co_await sim_hands(p); !s) co_return s;
    if (abort_) co_return Error{Errc::kCancelled, "aborted during the changeover"};
  }
  bus_.emit("operator", {{"actions", c.actions}, {"point", p.index}},
            confirmed_by_ ? *confirmed_by_ : std::string("sim-operator"));
  surface_ = p.surface;
  height_ = p.height_m;
  co_return ok_status();
}

// Commits the open point and waits until it is in the database, so that "point" events (and
// the next point) follow a committed point. A failed commit (disk full, database gone) is a fault
// of the run: the point is announced "not_stored" and the sweep stops (exit 2), since every later
// point would fail the same way.
asio::awaitable<Status> SweepRunner::commit(Run& r, const sweep::PointSpec& p, const std::string& status,
                                            const std::string& reason,
                                            std::shared_ptr<const analysis::PointAnalysis> a) {
  const Status stored = co_await await_status([&](auto d) {
    store_.commit_point(r.id, p, status, reason, a,
                        [this, d](Status s) mutable { asio::post(io_, [d, s]() mutable { d(s); }); });
  });
  if (!stored) {
    const std::string why = "storage: " + stored.error().what();
    bus_.emit("fault", {{"run", r.id}, {"error", why}});
    bus_.emit("point", {{"run", r.id}, {"point", p.index}, {"status", "not_stored"}, {"reason", why}}, "rigd", false);
    r.exit_code = 2;
  }
  co_return stored;
}

// A failed point is committed with its reason; returns true when the sweep stops here.
asio::awaitable<bool> SweepRunner::point_failed(Run& r, const sweep::PointSpec& p, const Status& s) {
  if (s.error().code == Errc::kCancelled) {  // stopped (abort, e-stop, shutdown): the run ends aborted
    store_.abort_point();
    abort_ = true;
    co_return true;
  }
  const std::string reason = s.error().what();  // named: GCC 12 and temporaries in co_await
  bus_.emit("fault", {{"point", p.index}, {"error", reason}});
  const std::shared_ptr<const analysis::PointAnalysis> none;
  if (!co_await commit(r, p, "failed", reason, none)) co_return true;
  ++r.points_failed;
  ++counters_.points_failed;
  r.done.insert(p.index);
  bus_.emit("point", {{"run", r.id}, {"point", p.index}, {"status", "failed"}, {"reason", reason}}, "rigd", false);
  if (r.sweep.on_fault == sweep::FaultPolicy::kAbort) co_return true;
  if (r.sweep.on_fault == sweep::FaultPolicy::kPause) {
    // Without a way to resume this process, stop: the run stays resumable with rigd --resume.
    bus_.emit("state", {{"event", "paused_after_fault"}, {"resumable_here", r.opt.controllable}}, "rigd", false);
    if (!r.opt.controllable) co_return true;
    paused_ = true;
  }
  co_return false;
}

// A recorded point: analysed on the worker, committed, reported. False: the sweep stops (the
// analysis threw, which fails the point, or the commit failed).
asio::awaitable<bool> SweepRunner::point_done(Run& r, const sweep::PointSpec& p, analysis::PointRecording& rec,
                                              double t_point) {
  dev_.fit_clocks(rec);
  const sweep::Sweep& sw = r.sweep;
  const sweep::Bench& bench = bench_;
  std::optional<analysis::AppliedCalibration> cal;
  if (r.calibration) cal = calibration::applied_for(*r.calibration, p.height_m, p.thrust > 0);
  auto job = [&rec, &sw, &bench, cal]() -> Result<std::shared_ptr<const analysis::PointAnalysis>> {
    return std::make_shared<const analysis::PointAnalysis>(analysis::analyse(rec, sw, bench, cal ? &*cal : nullptr));
  };
  auto analysed = co_await offload(workers_, std::move(job));
  if (!analysed) {
    const Status failed = Error{analysed.error().code, "analysis: " + analysed.error().message};
    co_return !co_await point_failed(r, p, failed);
  }
  const auto a = *analysed;
  // Data that cannot be graded (misaligned, or a simulator that fell behind) is kept, not graded.
  const std::vector<std::string>& invalid = a->invalid;
  std::string reason;
  for (const auto& w : invalid) reason += (reason.empty() ? "" : "; ") + w;
  const std::string status = invalid.empty() ? "done" : "invalid";
  if (!co_await commit(r, p, status, reason, a)) co_return false;
  r.done.insert(p.index);
  if (invalid.empty()) {
    ++r.points_done;
    ++counters_.points_done;
  } else {  // neither done nor failed: left out of the run's table, and the exit code says so
    ++r.points_invalid;
    ++counters_.points_invalid;
  }
  const double overhead_ms = (steady_now_s() - t_point - waited_s_) * 1e3;
  counters_.last_pair_rate = pair_rate(rec);
  nlohmann::json mse;
  for (const auto& [m, res] : a->methods) mse[m] = analysis::headline(res.score).best.mse;
  if (a->verdict != sweep::Verdict::kPass || !invalid.empty()) r.exit_code = std::max(r.exit_code, 1);
  bus_.emit("point",
            {{"run", r.id},
             {"point", p.index},
             {"status", status},
             {"reason", reason},
             {"verdict", invalid.empty() ? sweep::to_string(a->verdict) : "not graded"},
             {"mse", mse},
             {"notes", a->notes},
             {"pair_rate", counters_.last_pair_rate},
             {"kit_min_gap_us", dev_.kit().timing().min_gap_us},
             {"overhead_ms", overhead_ms},
             {"writer_queue_max", store_.writer().max_queue_depth()},
             {"pulses", rec.pulses.size()},
             {"mocap", rec.mocap.size()},
             {"telemetry", rec.telemetry.size()},
             {"host", rec.host.to_json()}},
            "rigd", false);
  co_return true;
}

void SweepRunner::finish(Run& r, const std::string& status) {
  dev_.drone().stop_motors();
  running_ = false;
  r.ended_s = steady_now_s();  // a finished run's status stays the same (nothing to push)
  state_ = "idle";
  if (r.exit_code == 0 && r.points_failed) r.exit_code = 1;
  store_.finish_run(r.id, status);
  // The table is the stored one (storage::run_summary), read once the run's rows are committed,
  // so the console, this event and the API show the same figures.
  store_.writer().post([this, id = r.id, code = r.exit_code, status](storage::Db& db) {
    nlohmann::json table = nlohmann::json::object();
    try {
      table = storage::run_summary(db, id);
    } catch (const std::exception& e) {  // the run still ends; the table says why it is empty
      table = {{"error", e.what()}};
    }
    asio::post(io_, [this, id, code, status, table]() {
      bus_.emit("state", {{"event", status}, {"run", id}, {"exit_code", code}, {"table", table}});
      if (on_run_end) on_run_end(id, code);
    });
  });
}

// Devices up, the kit's identity recorded; false when the run cannot start.
asio::awaitable<bool> SweepRunner::start_run(Run& r) {
  if (const Status s = co_await dev_.ensure_up(); !s) {
    bus_.emit("fault", {{"run", r.id}, {"error", s.error().what()}});
    r.exit_code = 2;
    co_return false;
  }
  nlohmann::json fop;
  std::map<int, uint32_t> by_id;
  for (const auto& [id, f] : dev_.kit().identity().sensors) {
    fop[std::to_string(id)] = f;
    by_id[id] = f;
  }
  store_.record_sensors(r.id, by_id);
  bus_.emit("state", {{"evalkit_firmware", dev_.kit().identity().firmware}, {"measured_fop_hz", fop}});
  co_return true;
}

// One position of the plan: pause, changeover, recovery, the point. False: the sweep stops.
asio::awaitable<bool> SweepRunner::run_position(Run& r, std::size_t i, std::size_t& next_changeover) {
  const auto& p = r.plan.order[i];
  r.current = i;
  if (paused_) {
    state_ = "paused";
    bus_.emit("state", {{"event", "paused"}, {"before_point", p.index}});
    while (paused_ && !abort_) co_await wait_for_wake();
    state_ = "running";
    if (abort_) co_return false;
    bus_.emit("state", {{"event", "resumed"}});
  }
  while (next_changeover < r.plan.changeovers.size() && r.plan.changeovers[next_changeover].before < i)
    ++next_changeover;
  if (r.done.count(p.index)) {  // committed before a crash: resume skips it
    surface_ = p.surface;
    height_ = p.height_m;
    co_return true;
  }
  Status co = ok_status();
  if (next_changeover < r.plan.changeovers.size() && r.plan.changeovers[next_changeover].before == i) {
    co = co_await changeover(r, r.plan.changeovers[next_changeover], p);
  } else if (p.surface != surface_ || std::abs(p.height_m - height_) > 1e-6) {
    // (A named value: GCC 12 cannot take a braced list of literals inside a co_await argument.)
    const sweep::Changeover restore{i, {"restore the point's set-up after a resume"}};
    co = co_await changeover(r, restore, p);
  }
  if (!co) {
    if (co.error().code == Errc::kCancelled) co_return false;  // an abort, not a fault
    bus_.emit("fault", {{"error", "changeover: " + co.error().what()}});
    r.exit_code = 2;
    co_return false;
  }
  if (abort_) co_return false;
  bus_.emit("progress",
            {{"run", r.id},
             {"point", p.index},
             {"position", i},
             {"points", r.plan.order.size()},
             {"eta_s", eta_s(r)},
             {"spec", p.to_json()}},
            "rigd", false);
  const std::function<bool()> cancelled = [this] { return abort_; };
  co_await dev_.recover(i, cancelled);
  if (abort_) co_return false;
  analysis::PointRecording rec = dev_.new_recording();
  const double t_point = steady_now_s();
  if (const Status s = co_await run_point(r, p, rec); !s) co_return !co_await point_failed(r, p, s);
  co_return co_await point_done(r, p, rec, t_point);
}

// A bug that throws out of the sweep coroutine must not leave the run hanging with the motors on
// (a detached coroutine's exception vanishes): motors off, motion stopped, the fault named, the
// run ended as aborted (resumable).
void SweepRunner::ended_by_exception(const std::shared_ptr<Run>& run, std::exception_ptr e) {
  if (!e) return;
  std::string what = "unknown exception";
  try {
    std::rethrow_exception(e);
  } catch (const std::exception& x) {
    what = x.what();
  } catch (...) {
  }
  dev_.stop_motion();
  bus_.emit("fault", {{"run", run->id}, {"error", "internal error in the sweep: " + what}});
  run->exit_code = 2;
  if (running_) finish(*run, "aborted");
}

asio::awaitable<void> SweepRunner::run_sweep(std::shared_ptr<Run> rp) {
  Run& r = *rp;
  r.started_s = steady_now_s();
  state_ = "starting";
  if (!co_await start_run(r)) {
    finish(r, "aborted");
    co_return;
  }
  std::size_t next_changeover = 0;
  state_ = "running";
  for (std::size_t i = 0; i < r.plan.order.size() && !abort_; ++i) {
    if (!co_await run_position(r, i, next_changeover)) break;
  }
  if (abort_) r.exit_code = 2;  // aborted: the run stays resumable
  finish(r, abort_ ? "aborted" : "finished");
}

}  // namespace rig::daemon
