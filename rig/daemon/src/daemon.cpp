#include "rig/daemon/daemon.hpp"

namespace rig::daemon {

Daemon::Daemon(boost::asio::io_context& io, sweep::Bench bench, Endpoints ep, storage::Writer& writer, SimLauncher* sim)
    : bench_(std::move(bench)),
      writer_(writer),
      loop_(io),
      store_(writer),
      bus_(store_),
      devices_(io, bench_, ep, store_, bus_, counters_),
      runner_(io, bench_, devices_, store_, bus_, counters_, loop_, sim),
      manual_(io, bench_, devices_, bus_, [this] { return runner_.running(); }) {
  loop_.start();
  runner_.on_run_end = [this](int64_t run, int code) {
    if (on_run_end) on_run_end(run, code);
    if (auto f = std::move(after_run_)) f();
  };
}

Daemon::~Daemon() = default;

void Daemon::submit(sweep::Sweep sw, SubmitOptions opt, std::function<void(Result<nlohmann::json>)> done) {
  if (manual_.leased() && !runner_.running()) {
    done(Error{Errc::kRejected, "the stand is leased for manual control by " + manual_.holder()});
    return;
  }
  runner_.submit(std::move(sw), std::move(opt), std::move(done));
}

// The runner learns it is stopping before motion stops: stopping the stand fails its pending
// move, and the point waiting on it resumes right there, inside stop_motion(), so it must already
// see the abort (else a Cancelled move would end the run as "finished", exit 0). Nothing runs in
// between: motion stops in the same call. The listeners (SSE streams, the console) hear of it after.
void Daemon::stop_now(const char* why) {
  runner_.stop();
  manual_.stop();
  devices_.stop_motion();
  bus_.emit("state", {{"event", "stopping"}, {"why", why}}, "rigd", false);
}

Status Daemon::release_lease(const std::string& lease) {
  auto s = manual_.release_lease(lease);
  if (s && on_lease_released) on_lease_released();
  return s;
}

std::optional<std::string> Daemon::busy_why() const {
  if (runner_.running()) {
    const auto run = runner_.status().value("run", nlohmann::json::object());
    return "a sweep is running (run " + run.value("id", nlohmann::json()).dump() + ")";
  }
  if (manual_.leased()) return "the stand is leased for manual control by " + manual_.holder();
  return std::nullopt;
}

Status Daemon::abort(const std::string& who) {
  if (auto s = runner_.abort(who); !s) return s;
  stop_now("abort");
  return ok_status();
}

Status Daemon::estop(const std::string& who) {
  devices_.drone().estop();  // first: the supervisor lock, before anything else runs
  stop_now("e-stop");
  ++counters_.estops;
  bus_.emit("command", {{"cmd", "estop"}}, who);
  return ok_status();
}

nlohmann::json Daemon::status() const {
  nlohmann::json st = runner_.status();
  st["bench"] = bench_.id;
  st["simulated"] = bench_.simulated;
  st["devices_up"] = devices_.up();
  if (!devices_.bring_up_error().empty()) st["bring_up_error"] = devices_.bring_up_error();
  st["devices"] = devices_.status();
  st["lease"] = manual_.status();
  st["writer_queue"] = writer_.queue_depth();
  st["scheduling"] = scheduling_;
  const auto& cal = runner_.calibration();
  st["calibration"] = cal ? nlohmann::json{{"id", (*cal)["id"]}, {"hash", (*cal)["hash"]},
                                           {"source_run", cal->value("source_run", nlohmann::json())}}
                          : nlohmann::json();
  return st;
}

void Daemon::shutdown(std::function<void()> done) {
  stop_now("shutdown");
  auto finish = [this, done]() {
    loop_.stop();
    devices_.close_all();
    done();
  };
  if (!runner_.running()) return finish();
  after_run_ = finish;  // the sweep coroutine sees the stop at its next step and ends the run
}

}  // namespace rig::daemon
