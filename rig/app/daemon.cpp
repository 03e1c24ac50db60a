#include "daemon.hpp"

#include <cmath>
#include <cstdio>
#include <ctime>
#include <random>
#include <set>

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/post.hpp>

#include "await.hpp"
#include "rig/version.hpp"

namespace rig::app {
namespace asio = boost::asio;

namespace {

std::string iso_now() {
  const std::time_t t = std::time(nullptr);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

nlohmann::json device_json(Lifecycle l, const Health& h) {
  return {{"lifecycle", to_string(l)}, {"health", to_string(h.level)}, {"reason", h.reason}};
}

// Reconnect policy for a device that dropped out: retry with backoff (0.25 s doubling to 2 s) for
// up to kReconnectWindowS, so a replug or a device reboot between points costs one point, not
// the rest of the sweep. An abort or e-stop ends the wait.
constexpr double kReconnectWindowS = 10;
// The longest stretch without a sample (host arrival times) between start and end [s].
template <class Samples>
double longest_gap(const Samples& samples, double start, double end) {
  double gap = 0, prev = start;
  for (const auto& s : samples) {
    gap = std::max(gap, s.host_time_s - prev);
    prev = s.host_time_s;
  }
  return std::max(gap, end - prev);
}

std::string secs(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", s);
  return b;
}

constexpr uint16_t kSupervisorLocked = 1 << 6;  // supervisor info bit 6, protocols/docs/crazyflie-behaviour.md

}  // namespace

struct Daemon::Run {
  int64_t id = 0;
  sweep::Sweep sweep;
  sweep::Plan plan;
  SubmitOptions opt;
  std::set<int> done;
  std::size_t current = 0;
  int exit_code = 0;
  double started_s = 0;
  std::vector<std::string> prompt;
  std::map<std::string, std::map<std::string, std::vector<double>>> table;  // method → surface → MSEs
  std::size_t points_done = 0, points_failed = 0;
};

Daemon::Daemon(asio::io_context& io, sweep::Bench bench, Endpoints ep, storage::Writer& writer, SimLauncher* sim)
    : io_(io), bench_(std::move(bench)), ep_(std::move(ep)), writer_(writer), sim_(sim) {
  height_ = bench_.stand.height_at_z_min_m;
  devices::GrblConfig gc;
  gc.path = ep_.stand;
  gc.baud = bench_.stand.baud;
  gc.has_z = bench_.stand.has_z;
  gc.limits = {bench_.stand.x_min_mm, bench_.stand.x_max_mm, bench_.stand.z_min_mm, bench_.stand.z_max_mm,
               bench_.stand.max_speed_mps * 60000};
  stand_ = std::make_unique<devices::GrblLinearStage>(io, gc);
  kit_ = std::make_unique<devices::RedSwallowKit>(io, ep_.kit, bench_.kit.baud);
  auto host_port = [](const std::string& s) {
    auto p = s.rfind(':');
    std::string h = s.substr(0, p);
    if (h.rfind("udp://", 0) == 0) h = h.substr(6);
    return std::pair<std::string, uint16_t>{h, static_cast<uint16_t>(std::stoi(s.substr(p + 1)))};
  };
  const auto [mh, mp] = host_port(ep_.mocap);
  mocap_ = std::make_unique<devices::NatNetMocapSource>(io, mh, mp, bench_.mocap.rigid_body_id);
  const auto [dh, dp] = host_port(ep_.drone);
  drone_ = std::make_unique<devices::CrtpDrone>(io, dh, dp);
  wake_ = std::make_unique<asio::steady_timer>(io);
  motor_timer_ = std::make_unique<asio::steady_timer>(io);
  up_timer_ = std::make_unique<asio::steady_timer>(io);
  mocap_->set_sink([this](const devices::MocapSample& m) {
    mocap_clock_.add(m.t_exposure_s, m.host_time_s);  // all frames, between points too
    if (!recording_) return;
    recording_->mocap.push_back(m);
    ++counters_.mocap_samples;
    store_mocap(writer_, m);
  });
}

Daemon::~Daemon() = default;

void Daemon::emit(const std::string& kind, const nlohmann::json& data, const std::string& who, bool store) {
  Event e{next_event_++, iso_now(), kind, data};
  if (store) log_event(writer_, run_ ? run_->id : 0, kind, who, data);
  recent_.push_back(e);
  if (recent_.size() > 256) recent_.pop_front();
  for (auto it = listeners_.begin(); it != listeners_.end();) {
    auto next = std::next(it);  // a listener may unsubscribe itself
    it->second(e);
    it = next;
  }
}

void Daemon::after_writes(std::function<void()> f) {
  writer_.post([&io = io_, f = std::move(f)](storage::Db&) { asio::post(io, f); });
}

int Daemon::subscribe(Listener l) {
  listeners_[next_listener_] = std::move(l);
  return next_listener_++;
}
void Daemon::unsubscribe(int id) {
  listeners_.erase(id);
}

// ---------------------------------------------------------------------------------------------
// Devices

void Daemon::bring_up() {
  if (bringing_up_ || devices_up_) return;
  bringing_up_ = true;
  asio::co_spawn(
      io_,
      [this]() -> asio::awaitable<void> {
        const Status s = co_await bring_up_devices();
        bringing_up_ = false;
        up_timer_->cancel();
        devices_up_ = s.ok();
        bring_up_error_ = s ? "" : s.error().what();
        emit("state", {{"event", s ? "devices_up" : "devices_failed"}, {"error", bring_up_error_}}, "rigd", false);
      },
      asio::detached);
}

asio::awaitable<Status> Daemon::bring_up_devices() {
  auto named = [](const char* what, Status s) -> Status {
    if (s) return s;
    return Error{s.error().code, std::string(what) + ": " + s.error().message};
  };
  if (stand_->lifecycle() != Lifecycle::kActive) {
    if (stand_->lifecycle() == Lifecycle::kUnconfigured) {
      if (auto s = co_await await_status([&](auto d) { stand_->connect(d); }); !s) co_return named("stand", s);
    }
    if (auto s =
            co_await await_status([&](auto d) { bench_.stand.home == "home" ? stand_->home(d) : stand_->unlock(d); });
        !s)
      co_return named("stand homing", s);
  }
  if (kit_->lifecycle() == Lifecycle::kUnconfigured) {
    if (auto s = co_await await_status([&](auto d) { kit_->connect(d); }); !s) co_return named("evalkit", s);
  }
  if (mocap_->lifecycle() == Lifecycle::kUnconfigured) {
    if (auto s = co_await await_status([&](auto d) { mocap_->connect(d); }); !s) co_return named("mocap", s);
  }
  if (drone_->lifecycle() == Lifecycle::kUnconfigured) {
    if (auto s = co_await await_status([&](auto d) { drone_->connect(d); }); !s) co_return named("crazyflie", s);
    if (auto s = co_await drone_telemetry(); !s) co_return named("crazyflie telemetry", s);
  }
  co_return ok_status();
}

asio::awaitable<Status> Daemon::drone_telemetry() {
  co_return co_await await_status([&](auto d) {
    drone_->start_log(
        1, {"motion.deltaX", "range.zrange", "gyro.y", "stateEstimate.vx", "acc.x", "motion.squal"}, 10,
        [this](const devices::TelemetrySample& s) {
          drone_clock_.add(s.t_drone_s, s.host_time_s);
          if (!recording_) return;
          recording_->telemetry.push_back(s);
          ++counters_.telemetry_samples;
          store_telemetry(writer_, s);
        },
        d);
  });
}

// What dropped out since the last point comes back (reconnect policy: once per point, with
// backoff inside kReconnectWindowS). Each attempt is an event.
asio::awaitable<Status> Daemon::retry(std::string device, std::function<void(std::function<void(Status)>)> connect) {
  double waited = 0;
  for (double step = 0.25;; step = std::min(2.0, step * 2)) {
    const Status k = co_await await_status(connect);
    if (k || abort_ || waited >= kReconnectWindowS) co_return k;
    if (waited == 0)
      std::fprintf(stderr, "  %s: %s; retrying for %.0f s\n", device.c_str(), k.error().what().c_str(),
                   kReconnectWindowS);
    co_await sleep_for(step);
    waited += step;
  }
}

asio::awaitable<void> Daemon::recover_devices(Run& run) {
  auto report = [&](const char* device, const Status& k) {
    emit("fault", {{"device", device}, {"recover", k ? "ok" : k.error().what()}, {"point", run.current}});
  };
  // A kit that failed (dropped, stalled) starts over: connect stops any stream
  // it may still be sending and says hello again.
  if (kit_->lifecycle() != Lifecycle::kUnconfigured && kit_->needs_resync()) kit_->close();
  if (kit_->lifecycle() == Lifecycle::kUnconfigured) {
    report("evalkit", co_await retry("evalkit", [&](auto d) { kit_->connect(d); }));
  }
  // A stand that timed out may have lost replies: resynchronise with a
  // soft reset (Grbl answers with its banner) and home again, as after an alarm.
  if (stand_->lifecycle() != Lifecycle::kActive || stand_->needs_resync()) {
    Status k = ok_status();
    // A critical alarm (hard or soft limit) ignores everything until a soft reset; connect
    // resets too. Then home or unlock as the bench says.
    if (stand_->lifecycle() == Lifecycle::kUnconfigured)
      k = co_await retry("stand", [&](auto d) { stand_->connect(d); });
    else
      k = co_await await_status([&](auto d) { stand_->reset(d); });
    if (k)
      k = co_await await_status([&](auto d) { bench_.stand.home == "home" ? stand_->home(d) : stand_->unlock(d); });
    report("stand", k);
  }
  if (mocap_->lifecycle() == Lifecycle::kUnconfigured) {
    report("mocap", co_await retry("mocap", [&](auto d) { mocap_->connect(d); }));
  }
  if (drone_->lifecycle() != Lifecycle::kUnconfigured && drone_->health().level == HealthLevel::kFaulted) {
    // The link was lost: the firmware drops log blocks after 1 s of silence, so start over.
    emit("fault", {{"device", "crazyflie"}, {"error", drone_->health().reason}, {"point", run.current}});
    drone_->close();
  }
  if (drone_->lifecycle() == Lifecycle::kUnconfigured) {
    // connect() + the telemetry block, as at bring-up.
    Status k = co_await retry("crazyflie", [&](auto d) { drone_->connect(d); });
    if (k) k = co_await drone_telemetry();
    report("crazyflie", k);
  }
}

// The readout window for this height: the echo (at 2h/c) and its tail, in a record that ends
// right after it, so the physics (not the link) limits the pair rate.
devices::KitSettings Daemon::kit_settings(const sweep::Sweep& sw, double height_m) const {
  devices::KitSettings ks;
  const auto& ps = sw.pulses;
  ks.binary = ps.binary;
  // ODR: the sweep's, or (0) the fastest one whose 340-sample record still holds this echo.
  ks.odr_div = ps.odr_div;
  if (ks.odr_div == 0) {
    ks.odr_div = 8;
    for (int n : {2, 4, 8}) {
      if (static_cast<int>(2 * height_m / 343.0 * 175000.0 / n) + 40 <= 340) {
        ks.odr_div = n;
        break;
      }
    }
  }
  const double fs = 175000.0 / ks.odr_div;
  const int echo = static_cast<int>(2 * height_m / 343.0 * fs);
  if (ps.count > 0 && ps.first == 0) {  // "count" without "first": a window that follows the height
    ks.count = std::min(ps.count, 340);
    ks.samples = std::clamp(echo - 12 + ks.count, ks.count, 340);
    ks.first = ks.samples - ks.count;
  } else {
    ks.samples = ps.samples;
    ks.first = ps.first;
    ks.count = ps.count;
  }
  return ks;
}

// ---------------------------------------------------------------------------------------------
// Commands

nlohmann::json Daemon::dry_run(const sweep::Sweep& sw) const {
  return sweep::plan(sw, bench_, surface_, height_).to_json();
}

void Daemon::submit(sweep::Sweep sw, SubmitOptions opt, std::function<void(Result<nlohmann::json>)> done) {
  if (running_) {
    done(Error{Errc::kRejected, "a sweep is running (run " + std::to_string(run_ ? run_->id : 0) +
                                    "); abort it or wait for it to finish"});
    return;
  }
  if (lease_ok(lease_)) {
    done(Error{Errc::kRejected, "the stand is leased for manual control by " + lease_who_});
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
  abort_ = false;
  paused_ = false;
  state_ = "starting";
  run_ = run;
  const nlohmann::json prov = {{"batrig", kVersion},
                               {"bench", bench_.id},
                               {"sensor_model", bench_.kit.sensor_model},
                               {"baseline_m", bench_.kit.baseline_m},
                               {"phase_sign", bench_.kit.phase_sign}};
  // The run row is created by the writer thread (SQLite's one writer); the sweep starts when it exists.
  writer_.post([this, run, prov, done](storage::Db& db) {
    auto info = open_run(db, run->sweep, bench_, prov, run->opt.resume);
    asio::post(io_, [this, run, info, done]() {
      if (!info) {
        running_ = false;
        state_ = "idle";
        done(info.error());
        return;
      }
      run->id = info->id;
      run->done.insert(info->done.begin(), info->done.end());
      ++counters_.runs_started;
      std::printf("run %lld%s\n", static_cast<long long>(run->id),
                  info->resumed
                      ? (" resumed: " + std::to_string(info->done.size()) + " points already committed").c_str()
                      : "");
      std::fflush(stdout);
      emit("state", {{"event", info->resumed ? "resumed" : "started"},
                     {"run", run->id},
                     {"sweep", run->sweep.name},
                     {"points", run->plan.order.size()},
                     {"who", run->opt.who}});
      done(nlohmann::json{{"run", run->id},
                          {"resumed", info->resumed},
                          {"points", run->plan.order.size()},
                          {"already_done", info->done.size()},
                          {"duration_s", run->plan.duration_s}});
      asio::co_spawn(io_, run_sweep(run), asio::detached);
    });
  });
}

Status Daemon::pause(const std::string& who) {
  if (!running_) return Error{Errc::kRejected, "no sweep is running"};
  paused_ = true;
  emit("command", {{"cmd", "pause"}}, who);
  return ok_status();
}

Status Daemon::resume(const std::string& who) {
  if (!running_) return Error{Errc::kRejected, "no sweep is running"};
  paused_ = false;
  wake_->cancel();
  emit("command", {{"cmd", "resume"}}, who);
  return ok_status();
}

void Daemon::stop_now(const char* why) {
  std::fprintf(stderr, "rigd: %s: feed hold, motors off\n", why);
  abort_ = running_;
  stand_->feed_hold();
  drone_->stop_motors();
  motor_timer_->cancel();
  wake_->cancel();
}

Status Daemon::abort(const std::string& who) {
  if (!running_) return Error{Errc::kRejected, "no sweep is running"};
  emit("command", {{"cmd", "abort"}}, who);
  stop_now("abort");
  return ok_status();
}

Status Daemon::estop(const std::string& who) {
  drone_->estop();
  stop_now("e-stop");
  ++counters_.estops;
  emit("command", {{"cmd", "estop"}}, who);
  return ok_status();
}

Status Daemon::confirm(const std::string& who) {
  if (!run_ || run_->prompt.empty()) return Error{Errc::kRejected, "no changeover is waiting for confirmation"};
  if (who.empty()) return Error{Errc::kInvalidArgument, "field 'who' (the operator's name) is required"};
  confirmed_by_ = who;
  wake_->cancel();
  return ok_status();
}

bool Daemon::lease_ok(const std::string& lease) const {
  return !lease.empty() && lease == lease_ && steady_now_s() < lease_until_;
}

Result<nlohmann::json> Daemon::take_lease(const std::string& who, double seconds) {
  if (running_) return Error{Errc::kRejected, "a sweep is running; manual control needs an idle rig"};
  if (lease_ok(lease_)) return Error{Errc::kRejected, "already leased by " + lease_who_};
  if (!(seconds > 0 && seconds <= 600)) return Error{Errc::kInvalidArgument, "field 'seconds' must be in (0, 600]"};
  static std::mt19937_64 rng{std::random_device{}()};
  char b[33];
  std::snprintf(b, sizeof b, "%016llx%016llx", static_cast<unsigned long long>(rng()),
                static_cast<unsigned long long>(rng()));
  lease_ = b;
  lease_who_ = who;
  lease_until_ = steady_now_s() + seconds;
  emit("command", {{"cmd", "lease"}, {"seconds", seconds}}, who);
  return nlohmann::json{{"lease", lease_}, {"who", who}, {"seconds", seconds}};
}

Status Daemon::release_lease(const std::string& lease) {
  if (lease != lease_ || lease_.empty()) return Error{Errc::kRejected, "not the current lease"};
  drone_->stop_motors();
  lease_.clear();
  emit("command", {{"cmd", "release"}}, lease_who_);
  return ok_status();
}

void Daemon::jog(const std::string& lease, double x_mm, double feed_mm_min, std::function<void(Status)> done) {
  if (!lease_ok(lease)) return done(Error{Errc::kRejected, "no valid lease (take one first; it may have expired)"});
  if (running_) return done(Error{Errc::kRejected, "a sweep is running"});
  if (x_mm < bench_.stand.x_min_mm || x_mm > bench_.stand.x_max_mm) {
    return done(Error{Errc::kInvalidArgument, "x_mm " + std::to_string(x_mm) + " is outside the soft limits [" +
                                                  std::to_string(bench_.stand.x_min_mm) + ", " +
                                                  std::to_string(bench_.stand.x_max_mm) + "] mm"});
  }
  emit("command", {{"cmd", "jog"}, {"x_mm", x_mm}, {"feed_mm_min", feed_mm_min}}, lease_who_);
  stand_->move_to(x_mm, std::nullopt, std::min(feed_mm_min, bench_.stand.max_speed_mps * 60000), std::move(done));
}

Status Daemon::motor_test(const std::string& lease, double thrust, double seconds) {
  if (!lease_ok(lease)) return Error{Errc::kRejected, "no valid lease (take one first; it may have expired)"};
  if (!(thrust >= 0 && thrust <= bench_.drone.max_thrust))
    return Error{Errc::kInvalidArgument,
                 "field 'thrust' must be in [0, " + std::to_string(bench_.drone.max_thrust) + "]"};
  if (!(seconds > 0 && seconds <= 10)) return Error{Errc::kInvalidArgument, "field 'seconds' must be in (0, 10]"};
  emit("command", {{"cmd", "motor_test"}, {"thrust", thrust}, {"seconds", seconds}}, lease_who_);
  drone_->spin(thrust);
  motor_timer_->expires_after(rig::seconds(seconds));
  motor_timer_->async_wait([this](boost::system::error_code) { drone_->stop_motors(); });
  return ok_status();
}

// Remaining time: the plan's estimate for the points not yet done, the current one included.
double Daemon::eta_s(const Run& r) const {
  double eta = 0;
  for (std::size_t i = r.current; i < r.plan.point_duration_s.size(); ++i) {
    if (!r.done.count(r.plan.order[i].index)) eta += r.plan.point_duration_s[i];
  }
  return eta;
}

nlohmann::json Daemon::status() const {
  nlohmann::json st = {{"state", state_},           {"bench", bench_.id},  {"simulated", bench_.simulated},
                       {"devices_up", devices_up_}, {"surface", surface_}, {"height_m", height_}};
  if (!bring_up_error_.empty()) st["bring_up_error"] = bring_up_error_;
  if (run_) {
    const Run& r = *run_;
    nlohmann::json run = {{"id", r.id},           {"sweep", r.sweep.name}, {"points", r.plan.order.size()},
                          {"current", r.current}, {"done", r.points_done}, {"failed", r.points_failed},
                          {"prompt", r.prompt},   {"running", running_}};
    run["eta_s"] = running_ ? eta_s(r) : 0.0;
    run["elapsed_s"] = steady_now_s() - r.started_s;
    if (r.current < r.plan.order.size()) run["point"] = r.plan.order[r.current].to_json();
    st["run"] = run;
  }
  st["devices"] = {{"stand", device_json(stand_->lifecycle(), stand_->health())},
                   {"evalkit", device_json(kit_->lifecycle(), kit_->health())},
                   {"mocap", device_json(mocap_->lifecycle(), mocap_->health())},
                   {"crazyflie", device_json(drone_->lifecycle(), drone_->health())}};
  st["devices"]["stand"]["x_mm"] = stand_->state().x_mm;
  st["devices"]["stand"]["state"] = stand_->state().state;
  st["lease"] = lease_ok(lease_) ? nlohmann::json{{"who", lease_who_}, {"remaining_s", lease_until_ - steady_now_s()}}
                                 : nlohmann::json(nullptr);
  st["writer_queue"] = writer_.queue_depth();
  return st;
}

void Daemon::shutdown(std::function<void()> done) {
  stop_now("shutdown");
  auto finish = [this, done]() {
    drone_->close();
    mocap_->close();
    kit_->close();
    stand_->close();
    done();
  };
  if (!running_) return finish();
  // The sweep coroutine sees abort_ at its next step and ends the run; wait for that.
  auto prev = on_run_end;
  on_run_end = [prev, finish](int64_t id, int code) {
    if (prev) prev(id, code);
    finish();
  };
}

// ---------------------------------------------------------------------------------------------
// The sweep

asio::awaitable<void> Daemon::wait_for_wake() {
  wake_->expires_at(asio::steady_timer::time_point::max());
  boost::system::error_code ec;
  co_await wake_->async_wait(asio::redirect_error(asio::use_awaitable, ec));
}

asio::awaitable<Status> Daemon::changeover(Run& run, const sweep::Changeover& c, const sweep::PointSpec& p) {
  for (const auto& a : c.actions) std::printf("  changeover: %s\n", a.c_str());
  std::fflush(stdout);
  if (!(bench_.simulated && run.opt.sim_operator)) {
    run.prompt = c.actions;
    confirmed_by_.reset();
    state_ = "waiting_for_operator";
    std::printf("  waiting for the operator: confirm on the web page or with rigctl confirm NAME\n");
    std::fflush(stdout);
    emit("prompt", {{"actions", c.actions}, {"point", p.index}, {"run", run.id}}, "rigd");
    while (!confirmed_by_ && !abort_) co_await wait_for_wake();
    run.prompt.clear();
    state_ = "running";
    if (abort_) co_return Error{Errc::kCancelled, "aborted while waiting for the operator"};
  }
  if (bench_.simulated) {  // the simulator's hands do the change (after the confirmation, if any)
    const std::string ctl = sim_->ready()["control"];
    if (p.surface != surface_) {
      if (auto s = sim_control(ctl, {{"cmd", "surface"}, {"name", p.surface}}); !s) co_return s;
    }
    if (!bench_.stand.has_z && std::abs(p.height_m - height_) > 1e-6) {
      if (auto s = sim_control(ctl, {{"cmd", "height"}, {"value", p.height_m}}); !s) co_return s;
    }
  }
  emit("operator", {{"actions", c.actions}, {"point", p.index}},
       confirmed_by_ ? *confirmed_by_ : std::string("sim-operator"));
  surface_ = p.surface;
  height_ = p.height_m;
  co_return ok_status();
}

asio::awaitable<Status> Daemon::run_point(Run& run, const sweep::PointSpec& p, PointRecording& rec) {
  const auto& pr = run.sweep.profile;
  const double feed = p.speed_mps * 60000;
  rec.height_m = p.height_m;
  const devices::KitSettings ks = kit_settings(run.sweep, p.height_m);
  if (auto s = co_await await_status([&](auto d) { kit_->configure(ks, d); }); !s) co_return s;
  rec.kit_ready_s = kit_->timing().min_gap_us * 1e-6;
  for (auto& si : rec.header.sensors) {
    si.nb_samples = ks.first + (ks.count ? ks.count : ks.samples - ks.first);
    si.first_skipped = ks.first;
    si.range_cm =
        protocols::rs_range_labels(si.nb_samples * 343.0 / (si.fop_hz / static_cast<double>(ks.odr_div)) / 2 * 1000,
                                   si.nb_samples, si.first_skipped, 1);
  }
  waited_s_ = 0;
  double t0 = steady_now_s();
  if (auto s = co_await await_status([&](auto d) {
        stand_->move_to(pr.x_from_mm, std::nullopt, std::min(feed * 2, bench_.stand.max_speed_mps * 60000), d);
      });
      !s)
    co_return s;
  waited_s_ += steady_now_s() - t0;
  if (p.thrust > 0) {
    // A locked supervisor (e-stop, or its watchdog after a lost link) ignores thrust until the
    // drone reboots: the point would silently run with the motors off.
    uint16_t bits = 0;
    const Status sv = co_await await_status([&](auto d) {
      drone_->supervisor_state([&bits, d](Result<uint16_t> r) mutable {
        if (r) bits = *r;
        d(r ? ok_status() : Status(r.error()));
      });
    });
    if (!sv) co_return sv;
    if (bits & kSupervisorLocked)
      co_return Error{Errc::kPermanent, "crazyflie: locked by its supervisor (e-stop or watchdog): reboot the drone"};
  }
  drone_->spin(p.thrust);
  co_await sleep_for(pr.settle_s);
  waited_s_ += pr.settle_s;
  recording_ = &rec;
  seq_ = 0;
  begin_point(writer_, run.id, p);
  std::optional<uint32_t> none;
  if (auto s = co_await await_status([&](auto d) {
        kit_->start(
            none, none,
            [this](const devices::KitRecord& k) {
              if (!recording_) return;
              recording_->pulses.push_back(k);
              ++counters_.pulses;
              // The kit stamps the trigger; the record can only leave once it is complete (the
              // minimum gap: window + kit overhead), which changes with the window from point to
              // point. Align the data-ready instant so that only transport delay remains.
              kit_clock_.add(static_cast<double>(k.time_us) * 1e-6 + kit_->timing().min_gap_us * 1e-6, k.host_time_s);
              store_pulse(writer_, seq_++, k);
            },
            d);
      });
      !s) {
    recording_ = nullptr;
    co_return s;
  }
  const double rec_start = steady_now_s();
  const uint64_t stand_garbled = stand_->garbled_lines(), kit_bad = kit_->stats().bad_frames + kit_->stats().bad_lines;
  co_await sleep_for(pr.static_s);
  waited_s_ += pr.static_s;
  rec.host_static_end = steady_now_s();
  Status motion = ok_status();
  t0 = steady_now_s();
  for (int leg = 0; leg < pr.legs && motion && !abort_; ++leg) {
    const double to = leg % 2 == 0 ? pr.x_to_mm : pr.x_from_mm;
    motion = co_await await_status([&](auto d) { stand_->move_to(to, std::nullopt, feed, d); });
    emit("progress",
         {{"run", run.id},
          {"point", p.index},
          {"position", run.current},
          {"points", run.plan.order.size()},
          {"leg", leg + 1},
          {"legs", pr.legs},
          {"eta_s", eta_s(run) - run.plan.point_duration_s[run.current] * (leg + 1) / pr.legs}},
         "rigd", false);
  }
  waited_s_ += steady_now_s() - t0;
  const double rec_end = steady_now_s();
  const Status kit_stopped = co_await await_status([&](auto d) { kit_->stop(d); });
  recording_ = nullptr;
  drone_->stop_motors();
  if (abort_) co_return Error{Errc::kCancelled, "aborted"};
  if (!motion) {
    stand_->feed_hold();
    co_return motion;
  }
  // A device that failed during the recording fails the point, with its reason.
  for (const Health& h : {kit_->health(), stand_->health(), drone_->health()}) {
    if (h.level == HealthLevel::kFaulted) co_return Error{Errc::kDisconnected, h.reason};
  }
  if (!kit_stopped) co_return kit_stopped;
  // Records that stopped coming (a stalled kit or link): a hole in the raw data.
  if (const double gap = longest_gap(rec.pulses, rec_start, rec_end); gap > 0.25) {
    co_return Error{Errc::kTimeout, "evalkit: records stopped for " + secs(gap) + " s during the point"};
  }
  // A Crazyflie link that dropped out and came back within the point: a hole in the telemetry
  // (optical flow, the onboard estimate) longer than the 0.5 s that counts as a lost link.
  if (const double gap = longest_gap(rec.telemetry, rec_start, rec_end); gap > 0.5) {
    co_return Error{Errc::kDisconnected,
                    "crazyflie: link lost during the point (telemetry gap of " + secs(gap) + " s)"};
  }
  // Garbage on a link: the kit's raw data has holes; the stand's replies can't be trusted.
  if (const uint64_t n = kit_->stats().bad_frames + kit_->stats().bad_lines - kit_bad; n > 0) {
    co_return Error{Errc::kTransient,
                    "evalkit: " + std::to_string(n) + " corrupt records during the point (bad CRC or garbled line)"};
  }
  if (const uint64_t n = stand_->garbled_lines() - stand_garbled; n > 0) {
    co_return Error{Errc::kTransient,
                    "stand: " + std::to_string(n) + " garbled lines from the controller during the point"};
  }
  if (mocap_->health().level != HealthLevel::kOk) co_return Error{Errc::kTransient, mocap_->health().reason};
  co_return motion;
}

asio::awaitable<void> Daemon::run_sweep(std::shared_ptr<Run> rp) {
  Run& r = *rp;
  r.started_s = steady_now_s();
  state_ = "starting";
  auto finish = [&](const std::string& status) {
    drone_->stop_motors();
    running_ = false;
    state_ = "idle";
    if (r.exit_code == 0 && r.points_failed) r.exit_code = 1;
    finish_run(writer_, r.id, status, r.exit_code == 0 ? "pass" : "fail");
    nlohmann::json table;
    for (const auto& [m, by] : r.table) {
      for (const auto& [s, v] : by) {
        double mean = 0;
        for (double x : v) mean += x / static_cast<double>(v.size());
        table[m][s] = mean;
      }
    }
    // Announced once it is in the database, so a client reacting to the event finds the rows.
    after_writes([this, id = r.id, code = r.exit_code, status, table]() {
      emit("state", {{"event", status}, {"run", id}, {"exit_code", code}, {"table", table}});
      if (on_run_end) on_run_end(id, code);
    });
  };
  while (bringing_up_) {  // the start-up bring-up is still going: wait for it, don't race it
    up_timer_->expires_at(asio::steady_timer::time_point::max());
    boost::system::error_code ec;
    co_await up_timer_->async_wait(asio::redirect_error(asio::use_awaitable, ec));
  }
  if (!devices_up_) {
    const Status s = co_await bring_up_devices();
    devices_up_ = s.ok();
    bring_up_error_ = s ? "" : s.error().what();
    if (!s) {
      std::fprintf(stderr, "rigd: %s\n", s.error().what().c_str());
      emit("fault", {{"run", r.id}, {"error", s.error().what()}});
      r.exit_code = 2;
      finish("aborted");
      co_return;
    }
  }
  {
    nlohmann::json fop;
    for (const auto& [id, f] : kit_->identity().sensors) fop[std::to_string(id)] = f;
    emit("state", {{"evalkit_firmware", kit_->identity().firmware}, {"measured_fop_hz", fop}});
  }
  std::size_t next_changeover = 0;
  state_ = "running";
  for (std::size_t i = 0; i < r.plan.order.size() && !abort_; ++i) {
    const auto& p = r.plan.order[i];
    r.current = i;
    if (paused_) {
      state_ = "paused";
      emit("state", {{"event", "paused"}, {"before_point", p.index}});
      while (paused_ && !abort_) co_await wait_for_wake();
      state_ = "running";
      if (abort_) break;
      emit("state", {{"event", "resumed"}});
    }
    while (next_changeover < r.plan.changeovers.size() && r.plan.changeovers[next_changeover].before < i)
      ++next_changeover;
    if (r.done.count(p.index)) {
      surface_ = p.surface;
      height_ = p.height_m;
      continue;  // committed before a crash: resume skips it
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
      std::fprintf(stderr, "rigd: changeover: %s\n", co.error().what().c_str());
      if (co.error().code != Errc::kCancelled) r.exit_code = 2;
      break;
    }
    std::printf("point %zu/%zu (#%d): %s, %.2f m, %.2f m/s, thrust %.2f ...\n", i + 1, r.plan.order.size(), p.index,
                p.surface.c_str(), p.height_m, p.speed_mps, p.thrust);
    std::fflush(stdout);
    emit("progress",
         {{"run", r.id}, {"point", p.index}, {"position", i}, {"points", r.plan.order.size()}, {"eta_s", eta_s(r)}},
         "rigd", false);
    co_await recover_devices(r);
    PointRecording rec;
    rec.header = kit_->header();
    rec.header.sensors.clear();
    for (const auto& [id, f] : kit_->identity().sensors) {
      protocols::RsSensorInfo si;
      si.id = id;
      si.fop_hz = f;
      rec.header.sensors.push_back(si);  // window filled in by run_point
    }
    const double t_point = steady_now_s();
    const Status s = co_await run_point(r, p, rec);
    if (!s) {
      std::fprintf(stderr, "  point failed: %s\n", s.error().what().c_str());
      if (s.error().code == Errc::kCancelled) {
        abort_point(writer_);
        break;
      }
      commit_point(writer_, r.id, p, "failed", s.error().what(), nullptr);
      ++r.points_failed;
      ++counters_.points_failed;
      r.done.insert(p.index);
      emit("fault", {{"point", p.index}, {"error", s.error().what()}});
      after_writes(
          [this, ev = nlohmann::json{
                     {"run", r.id}, {"point", p.index}, {"status", "failed"}, {"reason", s.error().what()}}]() {
            emit("point", ev, "rigd", false);
          });
      if (r.sweep.on_fault == sweep::FaultPolicy::kAbort) break;
      if (r.sweep.on_fault == sweep::FaultPolicy::kPause) {
        if (!r.opt.controllable) {  // nobody could resume this process: stop; the run stays resumable
          std::fprintf(stderr, "  paused after the fault (on_fault: pause): rigd --resume continues the run\n");
          break;
        }
        std::fprintf(stderr, "  paused after the fault (on_fault: pause): resume continues, abort ends\n");
        paused_ = true;
      }
      continue;
    }
    rec.kit_clock = kit_clock_.fit();
    rec.mocap_clock = mocap_clock_.fit();
    rec.drone_clock = drone_clock_.fit();
    const PointAnalysis a = analyse(rec, r.sweep, bench_);
    commit_point(writer_, r.id, p, "done", "", &a);
    r.done.insert(p.index);
    ++r.points_done;
    ++counters_.points_done;
    const double overhead_ms = (steady_now_s() - t_point - waited_s_) * 1e3;
    double kit_rate = 0;
    if (rec.pulses.size() > 2) {
      kit_rate = 0.5 * static_cast<double>(rec.pulses.size() - 1) /
                 (static_cast<double>(rec.pulses.back().time_us - rec.pulses.front().time_us) * 1e-6);
    }
    counters_.last_pair_rate = kit_rate;
    std::printf("  timing: %.1f pairs/s (kit min gap %u us), daemon overhead %.0f ms, writer queue max %zu\n", kit_rate,
                kit_->timing().min_gap_us, overhead_ms, writer_.max_queue_depth());
    nlohmann::json mse;
    for (const auto& [m, res] : a.methods) {
      r.table[m][p.surface].push_back(res.score.accepted_best.mse);
      mse[m] = res.score.accepted_best.mse;
    }
    std::printf("  %zu pulses, %zu mocap, %zu telemetry | MSE batrig %.4f, paper %.4f, flow %.4f, onboard %.4f -> %s\n",
                rec.pulses.size(), rec.mocap.size(), rec.telemetry.size(), a.methods.at("batrig").score.all_best.mse,
                a.methods.at("paper").score.accepted_best.mse, a.methods.at("flow").score.accepted_best.mse,
                a.methods.at("onboard").score.accepted_best.mse, sweep::to_string(a.verdict));
    for (const auto& n : a.notes) std::printf("  note: %s\n", n.c_str());
    if (a.verdict != sweep::Verdict::kPass) r.exit_code = std::max(r.exit_code, 1);
    std::fflush(stdout);
    const nlohmann::json point_event = {
        {"run", r.id}, {"point", p.index},      {"status", "done"},          {"verdict", sweep::to_string(a.verdict)},
        {"mse", mse},  {"pair_rate", kit_rate}, {"overhead_ms", overhead_ms}};
    after_writes([this, point_event]() { emit("point", point_event, "rigd", false); });
  }
  if (abort_) r.exit_code = 2;  // aborted: the run stays resumable
  finish(abort_ ? "aborted" : "finished");
}

}  // namespace rig::app
