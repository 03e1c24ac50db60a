// rigd: runs a sweep on a bench (real or simulated) and stores everything in SQLite.
//
//   rigd --bench fixtures/bench-sim.json --run fixtures/sweeps/demo.json [--db FILE] [--seed N]
//   rigd --bench fixtures/bench-sim.json --resume fixtures/sweeps/demo.json
//   rigd --bench fixtures/bench-sim.json --dry-run fixtures/sweeps/paper.json
//
// One io_context runs every driver and the sweep coroutine; SQLite is written by the storage
// writer thread. A simulated bench starts rig-sim itself and performs changeovers through its
// control channel (the simulated operator); on a real bench the operator confirms each changeover
// on stdin. SIGINT/SIGTERM: feed hold, motors off, kit stopped, the open point rolled back, the
// run left resumable. Exit status: 0 all points pass, 1 some point marginal or failed, 2 error.

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include "await.hpp"
#include "control_socket.hpp"
#include "point_analysis.hpp"
#include "rig/devices/drone.hpp"
#include "rig/devices/grbl_linear_stage.hpp"
#include "rig/devices/mocap_source.hpp"
#include "rig/devices/ultrasonic_kit.hpp"
#include "rig/version.hpp"
#include "run_store.hpp"
#include "sim_launcher.hpp"

namespace {

using namespace rig;
namespace asio = boost::asio;
namespace fs = std::filesystem;

int fail(const std::string& m) {
  std::cerr << "rigd: " << m << "\n";
  return 2;
}

struct Rig {
  sweep::Bench bench;
  sweep::Sweep sweep;
  sweep::Plan plan;
  std::unique_ptr<app::SimLauncher> sim;
  std::unique_ptr<storage::Writer> writer;
  std::unique_ptr<devices::GrblLinearStage> stand;
  std::unique_ptr<devices::RedSwallowKit> kit;
  std::unique_ptr<devices::NatNetMocapSource> mocap;
  std::unique_ptr<devices::CrtpDrone> drone;
  app::RunInfo run;
  std::string surface = "table";
  double height = 0.56;
  bool abort = false;
  int exit_code = 0;
  std::map<std::string, std::map<std::string, std::vector<double>>> table;  // method → surface → MSEs
  app::PointRecording* recording = nullptr;                                 // the point being recorded
  int seq = 0;
  double waited_s = 0;  // time the point spent in motion, settling and the static segment
  timesync::ClockTracker kit_clock, mocap_clock, drone_clock;  // continuous, over the whole run
  // Control (rigctl): pause between points, operator confirmations; a cancelled timer wakes.
  bool paused = false, use_control = false;
  std::optional<std::string> confirmed_by;
  std::vector<std::string> prompt;
  std::unique_ptr<asio::steady_timer> wake;
  std::size_t current = 0;
  std::string state = "starting";
};

asio::awaitable<void> wait_for_wake(Rig& r) {
  r.wake->expires_at(asio::steady_timer::time_point::max());
  boost::system::error_code ec;
  co_await r.wake->async_wait(asio::redirect_error(asio::use_awaitable, ec));
}

std::pair<std::string, uint16_t> host_port(const std::string& s) {
  auto p = s.rfind(':');
  std::string h = s.substr(0, p);
  if (h.rfind("udp://", 0) == 0) h = h.substr(6);
  return {h, static_cast<uint16_t>(std::stoi(s.substr(p + 1)))};
}

// Reconnect policy for a device that dropped out: retry with backoff (0.25 s doubling to 2 s) for
// up to kReconnectWindowS, so a replug or a device reboot between points costs one point, not
// the rest of the sweep. An abort or e-stop ends the wait.
constexpr double kReconnectWindowS = 10;
template <class Connect>
asio::awaitable<Status> reconnect(Rig& r, const char* device, Connect connect) {
  double waited = 0;
  for (double step = 0.25;; step = std::min(2.0, step * 2)) {
    const Status k = co_await app::await_status(connect);
    if (k || r.abort || waited >= kReconnectWindowS) co_return k;
    if (waited == 0)
      std::fprintf(stderr, "  %s: %s; retrying for %.0f s\n", device, k.error().what().c_str(), kReconnectWindowS);
    co_await app::sleep_for(step);
    waited += step;
  }
}

asio::awaitable<Status> changeover(Rig& r, const sweep::Changeover& c, const sweep::PointSpec& p) {
  for (const auto& a : c.actions) std::printf("  changeover: %s\n", a.c_str());
  if (r.bench.simulated) {
    const std::string ctl = r.sim->ready()["control"];
    if (p.surface != r.surface) {
      if (auto s = app::sim_control(ctl, {{"cmd", "surface"}, {"name", p.surface}}); !s) co_return s;
    }
    if (!r.bench.stand.has_z && std::abs(p.height_m - r.height) > 1e-6) {
      if (auto s = app::sim_control(ctl, {{"cmd", "height"}, {"value", p.height_m}}); !s) co_return s;
    }
    app::log_event(*r.writer, r.run.id, "operator", "sim-operator", {{"actions", c.actions}, {"point", p.index}});
  } else if (r.use_control) {
    std::printf("  waiting for the operator: rigctl confirm <name>\n");
    std::fflush(stdout);
    r.prompt = c.actions;
    r.confirmed_by.reset();
    r.state = "waiting_for_operator";
    while (!r.confirmed_by && !r.abort) co_await wait_for_wake(r);
    r.prompt.clear();
    r.state = "running";
    if (r.abort) co_return Error{Errc::kCancelled, "aborted while waiting for the operator"};
    app::log_event(*r.writer, r.run.id, "operator", *r.confirmed_by, {{"actions", c.actions}, {"point", p.index}});
  } else {
    std::printf("  operator: do the above, then type your name and press Enter: ");
    std::fflush(stdout);
    std::string who;
    std::getline(std::cin, who);
    app::log_event(*r.writer, r.run.id, "operator", who.empty() ? "unknown" : who,
                   {{"actions", c.actions}, {"point", p.index}});
  }
  r.surface = p.surface;
  r.height = p.height_m;
  co_return ok_status();
}

// The readout window for this height: the echo (at 2h/c) and its tail, in a record that ends
// right after it, so the physics (not the link) limits the pair rate.
devices::KitSettings kit_settings(const Rig& r, double height_m) {
  devices::KitSettings ks;
  const auto& ps = r.sweep.pulses;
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

asio::awaitable<Status> run_point(Rig& r, const sweep::PointSpec& p, app::PointRecording& rec) {
  const auto& pr = r.sweep.profile;
  const double feed = p.speed_mps * 60000;
  rec.height_m = p.height_m;
  const devices::KitSettings ks = kit_settings(r, p.height_m);
  if (auto s = co_await app::await_status([&](auto d) { r.kit->configure(ks, d); }); !s) co_return s;
  rec.kit_ready_s = r.kit->timing().min_gap_us * 1e-6;
  for (auto& si : rec.header.sensors) {
    si.nb_samples = ks.first + (ks.count ? ks.count : ks.samples - ks.first);
    si.first_skipped = ks.first;
    si.range_cm =
        protocols::rs_range_labels(si.nb_samples * 343.0 / (si.fop_hz / static_cast<double>(ks.odr_div)) / 2 * 1000,
                                   si.nb_samples, si.first_skipped, 1);
  }
  r.waited_s = 0;
  double t0 = steady_now_s();
  if (auto s = co_await app::await_status([&](auto d) {
        r.stand->move_to(pr.x_from_mm, std::nullopt, std::min(feed * 2, r.bench.stand.max_speed_mps * 60000), d);
      });
      !s)
    co_return s;
  r.waited_s += steady_now_s() - t0;
  r.drone->spin(p.thrust);
  co_await app::sleep_for(pr.settle_s);
  r.waited_s += pr.settle_s;
  r.recording = &rec;
  r.seq = 0;
  app::begin_point(*r.writer, r.run.id, p);
  std::optional<uint32_t> none;
  if (auto s = co_await app::await_status([&](auto d) {
        r.kit->start(
            none, none,
            [&r](const devices::KitRecord& k) {
              if (!r.recording) return;
              r.recording->pulses.push_back(k);
              // The kit stamps the trigger; the record can only leave once it is complete (the
              // minimum gap: window + kit overhead), which changes with the window from point to
              // point. Align the data-ready instant so that only transport delay remains.
              r.kit_clock.add(static_cast<double>(k.time_us) * 1e-6 + r.kit->timing().min_gap_us * 1e-6, k.host_time_s);
              app::store_pulse(*r.writer, r.seq++, k);
            },
            d);
      });
      !s) {
    co_return s;
  }
  co_await app::sleep_for(pr.static_s);
  r.waited_s += pr.static_s;
  rec.host_static_end = steady_now_s();
  Status motion = ok_status();
  t0 = steady_now_s();
  for (int leg = 0; leg < pr.legs && motion && !r.abort; ++leg) {
    const double to = leg % 2 == 0 ? pr.x_to_mm : pr.x_from_mm;
    motion = co_await app::await_status([&](auto d) { r.stand->move_to(to, std::nullopt, feed, d); });
  }
  r.waited_s += steady_now_s() - t0;
  co_await app::await_status([&](auto d) { r.kit->stop(d); });
  r.recording = nullptr;
  r.drone->stop_motors();
  if (r.abort) co_return Error{Errc::kCancelled, "aborted"};
  if (!motion) {
    r.stand->feed_hold();
    co_return motion;
  }
  // A device that failed during the recording fails the point, with its reason.
  for (const Health& h : {r.kit->health(), r.stand->health(), r.drone->health()}) {
    if (h.level == HealthLevel::kFaulted) co_return Error{Errc::kDisconnected, h.reason};
  }
  if (r.mocap->health().level != HealthLevel::kOk) co_return Error{Errc::kTransient, r.mocap->health().reason};
  co_return motion;
}

asio::awaitable<void> run_sweep(Rig& r) {
  auto step = [&](const char* what, Status s) {
    if (!s) std::fprintf(stderr, "rigd: %s: %s\n", what, s.error().what().c_str());
    return s.ok();
  };
  // Devices up.
  if (!step("stand", co_await app::await_status([&](auto d) { r.stand->connect(d); }))) goto fail;
  if (!step("stand homing", co_await app::await_status(
                                [&](auto d) { r.bench.stand.home == "home" ? r.stand->home(d) : r.stand->unlock(d); })))
    goto fail;
  if (!step("evalkit", co_await app::await_status([&](auto d) { r.kit->connect(d); }))) goto fail;
  {
    nlohmann::json fop;
    for (const auto& [id, f] : r.kit->identity().sensors) fop[std::to_string(id)] = f;
    app::log_event(*r.writer, r.run.id, "state", "rigd",
                   {{"evalkit_firmware", r.kit->identity().firmware}, {"measured_fop_hz", fop}});
  }
  if (!step("evalkit configuration",
            co_await app::await_status([&](auto d) { r.kit->configure(kit_settings(r, r.height), d); })))
    goto fail;
  if (!step("mocap", co_await app::await_status([&](auto d) { r.mocap->connect(d); }))) goto fail;
  if (!step("crazyflie", co_await app::await_status([&](auto d) { r.drone->connect(d); }))) goto fail;
  if (!step("crazyflie telemetry", co_await app::await_status([&](auto d) {
              r.drone->start_log(
                  1, {"motion.deltaX", "range.zrange", "gyro.y", "stateEstimate.vx", "acc.x", "motion.squal"}, 10,
                  [&r](const devices::TelemetrySample& s) {
                    if (!r.recording) return;
                    r.recording->telemetry.push_back(s);
                    r.drone_clock.add(s.t_drone_s, s.host_time_s);
                    app::store_telemetry(*r.writer, s);
                  },
                  d);
            })))
    goto fail;
  r.mocap->set_sink([&r](const devices::MocapSample& m) {
    r.mocap_clock.add(m.t_exposure_s, m.host_time_s);  // all frames, between points too
    if (!r.recording) return;
    r.recording->mocap.push_back(m);
    app::store_mocap(*r.writer, m);
  });
  {
    std::set<int> done(r.run.done.begin(), r.run.done.end());
    std::size_t next_changeover = 0;
    r.state = "running";
    for (std::size_t i = 0; i < r.plan.order.size() && !r.abort; ++i) {
      const auto& p = r.plan.order[i];
      r.current = i;
      if (r.paused) {
        r.state = "paused";
        app::log_event(*r.writer, r.run.id, "state", "rigd", {{"event", "paused"}, {"before_point", p.index}});
        while (r.paused && !r.abort) co_await wait_for_wake(r);
        r.state = "running";
        if (r.abort) break;
        app::log_event(*r.writer, r.run.id, "state", "rigd", {{"event", "resumed"}});
      }
      while (next_changeover < r.plan.changeovers.size() && r.plan.changeovers[next_changeover].before < i)
        ++next_changeover;
      if (done.count(p.index)) {
        r.surface = p.surface;
        r.height = p.height_m;
        continue;  // committed before a crash: resume skips it
      }
      if (next_changeover < r.plan.changeovers.size() && r.plan.changeovers[next_changeover].before == i) {
        if (!step("changeover", co_await changeover(r, r.plan.changeovers[next_changeover], p))) goto fail;
      } else if (p.surface != r.surface || std::abs(p.height_m - r.height) > 1e-6) {
        sweep::Changeover c{i, {"restore the point's set-up after a resume"}};
        if (!step("changeover", co_await changeover(r, c, p))) goto fail;
      }
      std::printf("point %zu/%zu (#%d): %s, %.2f m, %.2f m/s, thrust %.2f ...\n", i + 1, r.plan.order.size(), p.index,
                  p.surface.c_str(), p.height_m, p.speed_mps, p.thrust);
      std::fflush(stdout);
      app::PointRecording rec;
      rec.header = r.kit->header();
      rec.header.sensors.clear();
      for (const auto& [id, f] : r.kit->identity().sensors) {
        protocols::RsSensorInfo si;
        si.id = id;
        si.fop_hz = f;
        rec.header.sensors.push_back(si);  // window filled in by run_point
      }
      // Reconnect what dropped out since the last point (reconnect policy: once per point).
      if (r.kit->lifecycle() == Lifecycle::kUnconfigured) {
        const Status k = co_await reconnect(r, "evalkit", [&](auto d) { r.kit->connect(d); });
        app::log_event(*r.writer, r.run.id, "fault", "rigd",
                       {{"device", "evalkit"}, {"reconnect", k ? "ok" : k.error().what()}});
      }
      if (r.stand->lifecycle() != Lifecycle::kActive) {
        Status k = ok_status();
        // A critical alarm (hard or soft limit) ignores everything until a soft reset; connect
        // resets too. Then home or unlock as the bench says.
        if (r.stand->lifecycle() == Lifecycle::kUnconfigured)
          k = co_await reconnect(r, "stand", [&](auto d) { r.stand->connect(d); });
        else
          k = co_await app::await_status([&](auto d) { r.stand->reset(d); });
        if (k)
          k = co_await app::await_status(
              [&](auto d) { r.bench.stand.home == "home" ? r.stand->home(d) : r.stand->unlock(d); });
        app::log_event(*r.writer, r.run.id, "fault", "rigd",
                       {{"device", "stand"}, {"recover", k ? "ok" : k.error().what()}});
      }
      const double t_point = steady_now_s();
      const Status s = co_await run_point(r, p, rec);
      if (!s) {
        std::fprintf(stderr, "  point failed: %s\n", s.error().what().c_str());
        if (s.error().code == Errc::kCancelled) {
          app::abort_point(*r.writer);
          break;
        }
        app::commit_point(*r.writer, r.run.id, p, "failed", s.error().what(), nullptr);
        app::log_event(*r.writer, r.run.id, "fault", "rigd", {{"point", p.index}, {"error", s.error().what()}});
        r.exit_code = std::max(r.exit_code, 1);
        if (r.sweep.on_fault == sweep::FaultPolicy::kAbort) break;
        if (r.sweep.on_fault == sweep::FaultPolicy::kPause) {
          if (!r.use_control) {  // nobody could resume this process: stop; the run stays resumable
            std::fprintf(stderr, "  paused after the fault (on_fault: pause): rigd --resume continues the run\n");
            break;
          }
          std::fprintf(stderr, "  paused after the fault (on_fault: pause): rigctl resume continues, abort ends\n");
          r.paused = true;
        }
        continue;
      }
      rec.kit_clock = r.kit_clock.fit();
      rec.mocap_clock = r.mocap_clock.fit();
      rec.drone_clock = r.drone_clock.fit();
      const app::PointAnalysis a = app::analyse(rec, r.sweep, r.bench);
      app::commit_point(*r.writer, r.run.id, p, "done", "", &a);
      const double overhead_ms = (steady_now_s() - t_point - r.waited_s) * 1e3;
      double kit_rate = 0;
      if (rec.pulses.size() > 2) {
        kit_rate = 0.5 * static_cast<double>(rec.pulses.size() - 1) /
                   (static_cast<double>(rec.pulses.back().time_us - rec.pulses.front().time_us) * 1e-6);
      }
      std::printf("  timing: %.1f pairs/s (kit min gap %u us), daemon overhead %.0f ms, writer queue max %zu\n",
                  kit_rate, r.kit->timing().min_gap_us, overhead_ms, r.writer->max_queue_depth());
      for (const auto& [m, res] : a.methods) r.table[m][p.surface].push_back(res.score.accepted_best.mse);
      std::printf(
          "  %zu pulses, %zu mocap, %zu telemetry | MSE batrig %.4f, paper %.4f, flow %.4f, onboard %.4f -> %s\n",
          rec.pulses.size(), rec.mocap.size(), rec.telemetry.size(), a.methods.at("batrig").score.all_best.mse,
          a.methods.at("paper").score.accepted_best.mse, a.methods.at("flow").score.accepted_best.mse,
          a.methods.at("onboard").score.accepted_best.mse, sweep::to_string(a.verdict));
      for (const auto& n : a.notes) std::printf("  note: %s\n", n.c_str());
      if (a.verdict != sweep::Verdict::kPass) r.exit_code = std::max(r.exit_code, 1);
      std::fflush(stdout);
    }
  }
  r.drone->stop_motors();
  if (r.abort) r.exit_code = 2;  // aborted: the run stays resumable
  app::finish_run(*r.writer, r.run.id, r.abort ? "aborted" : "finished", r.exit_code == 0 ? "pass" : "fail");
  co_return;
fail:
  r.exit_code = 2;
  if (r.drone) r.drone->stop_motors();
  co_return;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> opt;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << "usage: rigd --bench FILE (--run SWEEP | --resume SWEEP | --dry-run SWEEP) [--db FILE] [--seed N]\n"
                   "            [--control SOCKET]     rigctl status|pause|resume|abort|estop|confirm NAME\n"
                   "            [--attach READY_JSON]  simulated bench: use a running rig-sim instead of starting one\n"
                   "       rigd --list-ports          USB serial ports with VID:PID and serial numbers\n";
      return 0;
    }
    if (a == "--list-ports") {
      for (const auto& p : transport::list_ports()) {
        std::printf("%-20s %-8s %04x:%04x %-22s %s %s\n", p.path.c_str(), p.transport.c_str(), p.vid < 0 ? 0 : p.vid,
                    p.pid < 0 ? 0 : p.pid, p.serial.c_str(), p.manufacturer.c_str(), p.description.c_str());
      }
      return 0;
    }
    if (a != "--bench" && a != "--run" && a != "--resume" && a != "--dry-run" && a != "--db" && a != "--seed" &&
        a != "--control" && a != "--attach") {
      return fail("unknown option '" + a + "'");
    }
    if (i + 1 >= argc) return fail("option " + a + " needs a value");
    opt[a] = argv[++i];
  }
  if (!opt.count("--bench")) return fail("--bench FILE is required");
  const int modes = static_cast<int>(opt.count("--run") + opt.count("--resume") + opt.count("--dry-run"));
  if (modes != 1) return fail("give exactly one of --run, --resume, --dry-run");
  const std::string sweep_path = opt.count("--run")      ? opt["--run"]
                                 : opt.count("--resume") ? opt["--resume"]
                                                         : opt["--dry-run"];
  Rig r;
  try {
    r.bench = sweep::load_bench(opt["--bench"]);
    r.sweep = sweep::load_sweep(sweep_path);
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  r.plan = sweep::plan(r.sweep, r.bench, r.surface, r.bench.stand.height_at_z_min_m);
  r.height = r.bench.stand.height_at_z_min_m;
  std::printf("sweep '%s' on bench '%s': %zu points, %zu changeovers, about %.0f s\n", r.sweep.name.c_str(),
              r.bench.id.c_str(), r.plan.order.size(), r.plan.changeovers.size(), r.plan.duration_s);
  for (const auto& pr : r.plan.problems) std::fprintf(stderr, "rigd: %s\n", pr.c_str());
  if (!r.plan.ok()) return fail("the sweep cannot run on this bench (see above); nothing moved");
  if (opt.count("--dry-run")) {
    std::cout << r.plan.to_json().dump(2) << "\n";
    return 0;
  }

  const fs::path bench_dir = fs::path(opt["--bench"]).parent_path();
  const std::string db_path = opt.count("--db") ? opt["--db"] : r.bench.database;
  if (auto dir = fs::path(db_path).parent_path(); !dir.empty()) fs::create_directories(dir);
  auto w = storage::Writer::open(db_path);
  if (!w) return fail(w.error().message);
  r.writer = std::move(w.value());

  std::string stand_path, kit_path, mocap_addr = r.bench.mocap.address, drone_link = r.bench.drone.link;
  if (r.bench.simulated) {
    r.sim = std::make_unique<app::SimLauncher>();
    char tmpl[] = "/tmp/rigd-sim.XXXXXX";
    const std::string run_dir = ::mkdtemp(tmpl);
    const std::string sim_bin = (fs::canonical("/proc/self/exe").parent_path() / "rig-sim").string();
    const std::string sim_cfg = (bench_dir / r.bench.sim_config).string();
    if (opt.count("--attach")) {
      if (auto s = r.sim->attach(opt["--attach"]); !s) return fail(s.error().message);
    } else if (auto s = r.sim->start(sim_bin, sim_cfg, opt.count("--seed") ? std::stoull(opt["--seed"]) : 1, run_dir);
               !s) {
      return fail(s.error().message);
    }
    std::printf("simulated rig up (rig-sim pid %d, control %s)\n", r.sim->pid(),
                r.sim->ready().value("control", "").c_str());
    auto res = [&](const std::string& spec) -> std::string {
      auto v = r.sim->resolve(spec);
      return v ? v.value() : spec;
    };
    stand_path = res(r.bench.stand.port.path);
    kit_path = res(r.bench.kit.port.path);
    mocap_addr = res(mocap_addr);
    drone_link = res(drone_link);
  } else {
    const auto ports = transport::list_ports();
    auto sp = transport::resolve_port(r.bench.stand.port, ports);
    auto kp = transport::resolve_port(r.bench.kit.port, ports);
    if (!sp) return fail("stand: " + sp.error().message);
    if (!kp) return fail("evalkit: " + kp.error().message);
    stand_path = *sp;
    kit_path = *kp;
  }

  const nlohmann::json prov = {{"batrig", kVersion},
                               {"bench", r.bench.id},
                               {"sensor_model", r.bench.kit.sensor_model},
                               {"baseline_m", r.bench.kit.baseline_m},
                               {"phase_sign", r.bench.kit.phase_sign}};
  {
    auto db = storage::Db::open(db_path, false);
    if (!db) return fail(db.error().message);
    auto run = app::open_run(**db, r.sweep, r.bench, prov, opt.count("--resume") > 0);
    if (!run) return fail(run.error().message);
    r.run = run.value();
  }
  std::printf(
      "run %lld%s\n", static_cast<long long>(r.run.id),
      r.run.resumed ? (" resumed: " + std::to_string(r.run.done.size()) + " points already committed").c_str() : "");
  app::log_event(*r.writer, r.run.id, "state", "rigd",
                 {{"event", r.run.resumed ? "resumed" : "started"}, {"sweep", r.sweep.name}});

  asio::io_context io;
  devices::GrblConfig gc;
  gc.path = stand_path;
  gc.baud = r.bench.stand.baud;
  gc.has_z = r.bench.stand.has_z;
  gc.limits = {r.bench.stand.x_min_mm, r.bench.stand.x_max_mm, r.bench.stand.z_min_mm, r.bench.stand.z_max_mm,
               r.bench.stand.max_speed_mps * 60000};
  r.stand = std::make_unique<devices::GrblLinearStage>(io, gc);
  r.kit = std::make_unique<devices::RedSwallowKit>(io, kit_path, r.bench.kit.baud);
  const auto [mh, mp] = host_port(mocap_addr);
  r.mocap = std::make_unique<devices::NatNetMocapSource>(io, mh, mp, r.bench.mocap.rigid_body_id);
  const auto [dh, dp] = host_port(drone_link);
  r.drone = std::make_unique<devices::CrtpDrone>(io, dh, dp);

  r.wake = std::make_unique<asio::steady_timer>(io);
  auto stop_now = [&](const char* why) {
    std::fprintf(stderr, "rigd: %s: feed hold, motors off\n", why);
    r.abort = true;
    r.stand->feed_hold();
    r.drone->stop_motors();
    r.wake->cancel();
  };
  asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](boost::system::error_code ec, int) {
    if (!ec) stop_now("signal");
  });
  std::unique_ptr<app::ControlSocket> control;
  if (opt.count("--control")) {
    r.use_control = true;
    control =
        std::make_unique<app::ControlSocket>(io, opt["--control"], [&](const nlohmann::json& q) -> nlohmann::json {
          const std::string cmd = q["cmd"];
          app::log_event(*r.writer, r.run.id, "command", q.value("who", "rigctl"), q);
          if (cmd == "status") {
            auto dev = [](Lifecycle l, Health h) {
              return nlohmann::json{{"lifecycle", to_string(l)}, {"health", to_string(h.level)}, {"reason", h.reason}};
            };
            nlohmann::json st = {{"run", r.run.id},
                                 {"state", r.state},
                                 {"points", r.plan.order.size()},
                                 {"current", r.current},
                                 {"prompt", r.prompt}};
            if (r.current < r.plan.order.size()) st["point"] = r.plan.order[r.current].to_json();
            st["devices"] = {{"stand", dev(r.stand->lifecycle(), r.stand->health())},
                             {"evalkit", dev(r.kit->lifecycle(), r.kit->health())},
                             {"mocap", dev(r.mocap->lifecycle(), r.mocap->health())},
                             {"crazyflie", dev(r.drone->lifecycle(), r.drone->health())}};
            st["devices"]["stand"]["x_mm"] = r.stand->state().x_mm;
            st["devices"]["stand"]["state"] = r.stand->state().state;
            return st;
          }
          if (cmd == "pause") {
            r.paused = true;
            return {{"note", "pauses before the next point"}};
          }
          if (cmd == "resume") {
            r.paused = false;
            r.wake->cancel();
            return {};
          }
          if (cmd == "abort") {
            stop_now("abort");
            return {};
          }
          if (cmd == "estop") {
            r.drone->estop();
            stop_now("e-stop");
            return {};
          }
          if (cmd == "confirm") {
            if (r.prompt.empty()) throw std::runtime_error("no changeover is waiting for confirmation");
            if (!q.contains("who") || !q["who"].is_string() || q["who"].get<std::string>().empty()) {
              throw std::runtime_error("field 'who' (the operator's name) is required");
            }
            r.confirmed_by = q["who"].get<std::string>();
            r.wake->cancel();
            return {};
          }
          throw std::runtime_error("unknown command '" + cmd + "' (status, pause, resume, abort, estop, confirm)");
        });
  }
  bool finished = false;
  asio::co_spawn(
      io,
      [&]() -> asio::awaitable<void> {
        co_await run_sweep(r);
        finished = true;
        signals.cancel();
        control.reset();
        r.drone->close();
        r.mocap->close();
        r.kit->close();
        r.stand->close();
      },
      asio::detached);
  io.run();
  r.writer->flush();
  if (!finished) r.exit_code = 2;

  std::printf("\nMSE (m/s)^2 per method and surface (mean over points)\n  %-12s", "method");
  std::set<std::string> surfaces;
  for (const auto& [m, by] : r.table)
    for (const auto& [s, v] : by) surfaces.insert(s);
  for (const auto& s : surfaces) std::printf(" %12s", s.c_str());
  std::printf("\n");
  for (const char* m : {"paper", "batrig", "flow", "onboard"}) {
    std::printf("  %-12s", m);
    for (const auto& s : surfaces) {
      const auto& v = r.table[m][s];
      double mean = 0;
      for (double x : v) mean += x / static_cast<double>(v.size());
      std::printf(" %12.4f", v.empty() ? NAN : mean);
    }
    std::printf("\n");
  }
  std::printf("results in %s (run %lld)\n", db_path.c_str(), static_cast<long long>(r.run.id));
  return r.exit_code;
}
