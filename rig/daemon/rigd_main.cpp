// rigd: the rig daemon. Drives a bench (real or simulated), runs sweeps, stores everything in
// SQLite and serves the REST API, the event stream and the web page.
//
//   rigd --bench fixtures/bench-sim.json                         serve; sweeps come over the API
//   rigd --bench fixtures/bench-sim.json --run SWEEP [--serve]   run one sweep (then keep serving)
//   rigd --bench fixtures/bench-sim.json --resume SWEEP          continue its newest unfinished run
//   rigd --bench fixtures/bench-sim.json --dry-run SWEEP         plan only; nothing moves
//
// One io_context runs every driver, the sweep coroutine and the HTTP server; SQLite is written
// by the storage writer thread and read by the reader threads. A simulated bench starts rig-sim
// itself. SIGINT/SIGTERM: feed hold, motors off, kit stopped, the open point rolled back, the run
// left resumable. Under systemd (Type=notify) it says READY once the API listens and pings the
// watchdog from the I/O thread. Exit status: 0 ok (serving: also when stopped by a signal; --run:
// all points pass), 1 --run: some point marginal or failed, 2 bad usage, an error, or a --run
// stopped or aborted.

#include <signal.h>
#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include "rig/api/api.hpp"
#include "rig/api/reports.hpp"
#include "rig/calibration/service.hpp"
#include "rig/core/time.hpp"
#include "rig/core/token_file.hpp"
#include "rig/daemon/bench_check.hpp"
#include "rig/daemon/console_reporter.hpp"
#include "rig/daemon/daemon.hpp"
#include "rig/daemon/event_log.hpp"
#include "rig/daemon/service_notify.hpp"
#include "rig/daemon/sim_launcher.hpp"
#include "rig/devices/radio_dongle.hpp"
#include "rig/health/service.hpp"
#include "rig/http/client.hpp"
#include "rig/http/server.hpp"
#include "rig/jobs/job_runner.hpp"
#include "rig/log/log.hpp"
#include "rig/rescore/service.hpp"
#include "rig/storage/reader_pool.hpp"
#include "rig/version.hpp"

namespace {

using namespace rig;
namespace asio = boost::asio;
namespace fs = std::filesystem;

int fail(const std::string& m) {
  std::cerr << "rigd: " << m << "\n";
  return 2;
}

/// A whole number in [0, max], the whole text; nullopt otherwise.
std::optional<uint64_t> whole_number(const std::string& s, uint64_t max) {
  uint64_t v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || v > max) return std::nullopt;
  return v;
}

/// "ADDR:PORT" (the port 0..65535; 0 picks a free one; "[::1]:8080" for IPv6), or nullopt.
std::optional<std::pair<std::string, uint16_t>> listen_address(const std::string& s) {
  const auto colon = s.rfind(':');
  if (colon == std::string::npos) return std::nullopt;
  const auto port = whole_number(s.substr(colon + 1), 65535);
  if (!port) return std::nullopt;
  std::string host = s.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  return std::pair{host, static_cast<uint16_t>(*port)};
}

struct Args {
  std::string bench, run, resume, dry_run, db, seed, http, web, attach, token_file, op = "sim", sched, data_dir;
  std::string log_level, log_file, jobs_dir, reports_dir, check_bench;
  bool serve = false, no_http = false, debug_hooks = false, list_ports = false;
  int modes() const { return !run.empty() + !resume.empty() + !dry_run.empty(); }
  const std::string& sweep_file() const { return !run.empty() ? run : !resume.empty() ? resume : dry_run; }
};

void define_options(CLI::App& app, Args& a) {
  app.add_option("--bench", a.bench, "the bench file (devices, limits, database, API)")->type_name("FILE");
  app.add_option("--run", a.run, "run this sweep file, then exit (with --serve: keep serving)")->type_name("SWEEP");
  app.add_option("--resume", a.resume, "continue the newest unfinished run of this sweep")->type_name("SWEEP");
  app.add_option("--dry-run", a.dry_run, "print the plan as JSON; nothing moves")->type_name("SWEEP");
  app.add_flag("--serve", a.serve, "keep serving after --run/--resume ends (the default without them)");
  app.add_option("--db", a.db, "the SQLite database (default: the bench's database)")->type_name("FILE");
  app.add_option("--seed", a.seed, "simulated bench: rig-sim's random seed (default 1)")->type_name("N");
  app.add_option("--http", a.http, "listen address (default: the bench's api.listen); port 0 picks a free one")
      ->type_name("ADDR:PORT");
  app.add_flag("--no-http", a.no_http, "no API (with --run only)");
  app.add_option("--token-file", a.token_file, "the API token's file (default: the bench's api.token_file)")
      ->type_name("FILE");
  app.add_option("--operator", a.op, "simulated bench: who does changeovers for --run (sim, or prompt asks)")
      ->type_name("sim|prompt");
  app.add_option("--web", a.web, "development: serve the page from this source tree's web/")->type_name("DIR");
  app.add_option("--data-dir", a.data_dir,
                 "the page and openapi.json (default: $RIGD_DATA_DIR, else ../share/batrig beside rigd)")
      ->type_name("DIR");
  app.add_option("--attach", a.attach, "simulated bench: use a running rig-sim (its READY line's JSON)")
      ->type_name("READY_JSON");
  app.add_option("--sched", a.sched,
                 "I/O thread scheduling fifo|rr|off[:PRIO] (default $RIG_SCHED, else the bench's, else fifo:10; "
                 "falls back to nice -10)")
      ->type_name("SPEC");
  app.add_option("--log-level", a.log_level,
                 "LEVEL[,LOGGER=LEVEL...] (default $SPDLOG_LEVEL, else info); trace on stand, kit, mocap or "
                 "crazyflie logs that device's traffic in hex")
      ->type_name("SPEC");
  app.add_option("--log-file", a.log_file, "also log to this file (rotated at 10 MiB, 5 kept)")->type_name("FILE");
  app.add_option("--jobs", a.jobs_dir, "the job files' directory (default: jobs/ beside the bench file)")
      ->type_name("DIR");
  app.add_option("--reports", a.reports_dir, "where a job's run reports go (default: reports/ beside the database)")
      ->type_name("DIR");
  app.add_flag("--list-ports", a.list_ports,
               "list USB serial ports and Crazyradios/Crazyflies on USB (VID:PID, serial number) and exit");
  app.add_option("--check-bench", a.check_bench,
                 "open every device of this bench file, identify it, check it against the bench, print a table "
                 "with the fix for each failure, and exit")
      ->type_name("FILE");
  app.add_flag("--debug-hooks", a.debug_hooks,
               "tests only: POST /api/v1/debug/stall blocks the I/O thread, /api/v1/debug/clock sets the job clock");
  app.set_version_flag("--version", std::string("rigd ") + kVersion);
  // An empty value is a mistake, not "unset": `--dry-run ''` served instead of planning (found by
  // the CLI fuzz, tests/integration/test_cli_fuzz.cpp).
  const CLI::Validator non_empty([](const std::string& v) { return v.empty() ? "must not be empty" : ""; }, "");
  for (CLI::Option* o : app.get_options()) {
    o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);  // later wins
    if (o->get_type_size() > 0) o->check(non_empty);
  }
  app.footer(
      "Logs go to the journal under systemd, else to stderr. Exit status: 0 ok (serving: also stopped by "
      "SIGTERM), 1 --run: a point missed its limits (--check-bench: a check failed), 2 bad usage, an error, or a "
      "--run stopped. See rigd(1).");
}

/// A usage error's text, or empty when the arguments make sense together.
std::string check_args(const Args& a) {
  if (!a.check_bench.empty() && (a.modes() || a.serve))
    return "--check-bench checks a bench and exits: drop --run/--resume/--dry-run/--serve";
  if (a.bench.empty()) return "--bench FILE is required";
  if (!a.seed.empty() && !whole_number(a.seed, UINT64_MAX))
    return "--seed must be a whole number >= 0, not '" + a.seed + "'";
  if (!a.http.empty() && !listen_address(a.http))
    return "--http must be ADDR:PORT with a port in 0..65535, not '" + a.http + "'";
  if (a.modes() > 1) return "give at most one of --run, --resume, --dry-run";
  if ((a.serve || a.modes() == 0) && a.no_http) return "--serve needs the HTTP API (drop --no-http)";
  if (a.op != "sim" && a.op != "prompt") return "--operator must be sim or prompt";
  return "";
}

int list_ports() {
  for (const auto& p : transport::list_ports()) {
    std::printf("%-20s %-8s %04x:%04x %-22s %s %s\n", p.path.c_str(), p.transport.c_str(), p.vid < 0 ? 0 : p.vid,
                p.pid < 0 ? 0 : p.pid, p.serial.c_str(), p.manufacturer.c_str(), p.description.c_str());
  }
  for (const auto& u : devices::list_usb_radio_devices()) {
    std::printf("usb:%03d:%03d          %-8s %04x:%04x %-22s %s %x.%02x\n", u.bus, u.address, "libusb", u.vid, u.pid,
                u.serial.c_str(), u.kind.c_str(), u.bcd_device >> 8, u.bcd_device & 0xFF);
  }
  return 0;
}

// Where the page, uPlot and the OpenAPI document are: --data-dir or $RIGD_DATA_DIR (an installed
// layout), else share/batrig beside this executable's prefix (installed), else the source tree
// when this is the build tree's rigd. Never the source tree for an installed rigd.
struct DataPaths {
  fs::path web, uplot, openapi;
};
fs::path exe_dir() {
  return fs::canonical("/proc/self/exe").parent_path();
}
std::optional<DataPaths> data_paths(const Args& a) {
  const char* env = std::getenv("RIGD_DATA_DIR");
  const fs::path dir = !a.data_dir.empty() ? fs::path(a.data_dir)
                       : env               ? fs::path(env)
                                           : exe_dir().parent_path() / "share" / "batrig";
  std::error_code ec;
  if (fs::exists(dir / "openapi.json", ec))
    return DataPaths{dir / "web", dir / "web" / "vendor" / "uplot", dir / "openapi.json"};
  if (a.data_dir.empty() && !env && exe_dir() == fs::path(RIG_BUILD_BIN_DIR)) {
    const fs::path src = RIG_SOURCE_DIR;
    return DataPaths{src / "web" / "public", src / "web" / "node_modules" / "uplot" / "dist",
                     src / "protocols" / "openapi.json"};
  }
  return std::nullopt;
}

/// Everything rigd holds for its lifetime, in the order it is made (and destroyed in reverse).
struct Setup {
  Args args;
  sweep::Bench bench;
  std::optional<sweep::Sweep> sweep;
  fs::path bench_dir;
  std::optional<DataPaths> data;
  std::string token, db_path;
  std::unique_ptr<storage::Writer> writer;
  std::unique_ptr<storage::ReaderPool> readers;
  daemon::Endpoints ep;
  std::unique_ptr<daemon::SimLauncher> sim;
};

/// Bench, sweep and plan (printed for --run/--dry-run). Returns an exit code to stop with, or
/// nullopt to go on.
std::optional<int> load_config(Setup& s) {
  try {
    s.bench = sweep::load_bench(s.args.bench);
    if (s.args.modes()) s.sweep = sweep::load_sweep(s.args.sweep_file());
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  auto sched = resolve_sched(s.args.sched.empty() ? nullptr : &s.args.sched, s.bench.scheduling);
  if (!sched) return fail(sched.error().message);
  s.bench.scheduling = sched.value();
  s.bench_dir = fs::path(s.args.bench).parent_path();
  if (!s.sweep) return std::nullopt;
  const auto plan = sweep::plan(*s.sweep, s.bench, "table", s.bench.stand.height_at_z_min_m);
  std::printf("sweep '%s' on bench '%s': %zu points, %zu changeovers, about %.0f s\n", s.sweep->name.c_str(),
              s.bench.id.c_str(), plan.order.size(), plan.changeovers.size(), plan.duration_s);
  for (const auto& pr : plan.problems) std::fprintf(stderr, "rigd: %s\n", pr.c_str());
  if (!plan.ok()) return fail("the sweep cannot run on this bench (see above); nothing moved");
  if (!s.args.dry_run.empty()) {
    std::cout << plan.to_json().dump(2) << "\n";
    return 0;
  }
  return std::nullopt;
}

/// The data dir, the API token, the database: an error's text, or empty.
std::string open_resources(Setup& s) {
  if (!s.args.no_http) {
    s.data = data_paths(s.args);
    if (!s.data)
      return "cannot find batrig's data (the web page, openapi.json) in " +
             (exe_dir().parent_path() / "share" / "batrig").string() + ": give --data-dir DIR";
  }
  // API token: --token-file, the bench's token_file (relative to the bench file) or inline token.
  s.token = s.bench.api.token;
  const std::string token_file = !s.args.token_file.empty()       ? s.args.token_file
                                 : s.bench.api.token_file.empty() ? ""
                                                                  : (s.bench_dir / s.bench.api.token_file).string();
  if (!token_file.empty()) {
    auto t = read_token_file(token_file);
    if (!t || t.value().size() < 16) return "cannot read an API token of at least 16 characters from " + token_file;
    s.token = t.value();
  }
  s.db_path = !s.args.db.empty() ? s.args.db : s.bench.database;
  if (auto dir = fs::path(s.db_path).parent_path(); !dir.empty()) fs::create_directories(dir);
  auto w = storage::Writer::open(s.db_path);
  if (!w) return w.error().message;
  s.writer = std::move(w.value());
  auto rp = storage::ReaderPool::open(s.db_path, 2);
  if (!rp) return rp.error().message;
  s.readers = std::move(rp.value());
  return "";
}

/// rig-sim for a simulated bench, else the bench's serial ports found by VID/PID/serial.
std::string open_devices(Setup& s) {
  const auto& b = s.bench;
  s.ep = daemon::Endpoints{b.stand.port.path, b.kit.port.path, b.mocap.address, b.drone.link, b.drone.simulated_dongle};
  if (!b.simulated) {
    const auto ports = transport::list_ports();
    auto sp = transport::resolve_port(b.stand.port, ports);
    auto kp = transport::resolve_port(b.kit.port, ports);
    if (!sp) return "stand: " + sp.error().message;
    if (!kp) return "evalkit: " + kp.error().message;
    s.ep.stand = *sp;
    s.ep.kit = *kp;
    return "";
  }
  s.sim = std::make_unique<daemon::SimLauncher>();
  char tmpl[] = "/tmp/rigd-sim.XXXXXX";
  const std::string run_dir = ::mkdtemp(tmpl);
  const std::string sim_bin = (exe_dir() / "rig-sim").string();
  const std::string sim_cfg = (s.bench_dir / b.sim_config).string();
  const uint64_t seed = s.args.seed.empty() ? 1 : *whole_number(s.args.seed, UINT64_MAX);
  auto st = !s.args.attach.empty() ? s.sim->attach(s.args.attach)
                                   : s.sim->start(sim_bin, sim_cfg, seed, run_dir, b.scheduling);
  if (!st) return st.error().message;
  log::get("rigd")->info("simulated rig up (rig-sim pid {}, control {})", s.sim->pid(),
                         s.sim->ready().value("control", ""));
  for (std::string* e : {&s.ep.stand, &s.ep.kit, &s.ep.mocap, &s.ep.drone, &s.ep.dongle}) {
    if (auto v = s.sim->resolve(*e)) *e = v.value();
  }
  return "";
}

/// --check-bench: every device opened and checked; 0 when all checks pass, 1 otherwise.
int check_bench_mode(Setup& s) {
  const auto& b = s.bench;
  if (b.simulated) {
    if (auto why = open_devices(s); !why.empty()) return fail(why);
  } else {
    // A port not found by its identity is a failed check, not the end of the others.
    s.ep = daemon::Endpoints{"", "", b.mocap.address, b.drone.link, b.drone.simulated_dongle};
    const auto ports = transport::list_ports();
    const auto resolve = [&](const transport::PortSpec& spec) {
      auto r = transport::resolve_port(spec, ports);
      return r ? r.value() : "!" + r.error().message;
    };
    s.ep.stand = resolve(b.stand.port);
    s.ep.kit = resolve(b.kit.port);
  }
  boost::asio::io_context io;
  const auto lines = daemon::check_bench(io, b, s.ep);
  std::cout << "bench '" << b.id << "' (" << s.args.bench << ")\n" << daemon::format_check_table(lines);
  for (const auto& l : lines)
    if (!l.pass) return 1;
  return 0;
}

Result<http::ServerConfig> server_config(const Setup& s) {
  const auto& a = s.bench.api;
  http::ServerConfig hc;
  const std::string listen = !s.args.http.empty() ? s.args.http : a.listen;
  const auto addr = listen_address(listen);
  if (!addr)
    return Error{Errc::kInvalidArgument, "api.listen must be ADDR:PORT with a port in 0..65535, not '" + listen + "'"};
  hc.address = addr->first;
  hc.port = addr->second;
  hc.token = s.token;
  hc.protect_reads = a.protect_reads;
  hc.protect_monitoring = a.protect_monitoring;
  hc.cors_origin = a.cors_origin;
  if (!a.tls_cert.empty()) {
    hc.tls_cert = s.bench_dir / a.tls_cert;
    hc.tls_key = s.bench_dir / a.tls_key;
  }
  // --web: a source-tree web/ (development of the page).
  const bool dev = !s.args.web.empty();
  const fs::path page = dev ? fs::path(s.args.web) / "public" : s.data->web;
  const fs::path uplot = dev ? fs::path(s.args.web) / "node_modules" / "uplot" / "dist" : s.data->uplot;
  hc.static_roots = {{"/", page}, {"/vendor/uplot/", uplot}};
  return hc;
}

std::string url_of(const http::ServerConfig& hc, uint16_t port) {
  http::Url u;  // the client's own spelling of an origin (IPv6 in brackets), so rigctl's --url matches
  u.scheme = hc.tls_cert.empty() ? "http" : "https";
  u.host = hc.address;
  u.port = port;
  return u.origin() + "/";
}

/// The API on the io_context (unless --no-http): its URL, or an error's text in `why`.
std::unique_ptr<http::Server> start_api(const Setup& s, asio::io_context& io, http::Router& router,
                                        api::ApiContext& api, std::string& url, std::string& why) {
  api.sweeps_dir = s.bench_dir / "sweeps";
  api.debug_hooks = s.args.debug_hooks;
  api.openapi = s.data ? s.data->openapi : fs::path();
  if (s.args.no_http) return nullptr;
  auto hc = server_config(s);
  if (!hc) {
    why = hc.error().message;
    return nullptr;
  }
  api::add_api_routes(router, api);
  auto server = std::make_unique<http::Server>(io, hc.value(), router);
  api.server = server.get();
  if (auto st = server->start(); !st) {
    why = st.error().message;
    return nullptr;
  }
  url = url_of(hc.value(), server->port());
  log::get("rigd")->info("listening on {} (web page and /api/v1)", url);
  return server;
}

/// rigd's URL as another machine (a webhook's receiver) can use it: a wildcard listen address
/// (0.0.0.0, ::) becomes this host's name.
std::string reachable_url(const std::string& url) {
  auto u = http::parse_url(url);
  if (!u || (u->host != "0.0.0.0" && u->host != "::")) return url;
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return url;
  u->host = name;
  return u->origin() + "/";
}

/// The nightly jobs (serving only): loaded from the jobs directory and the database, started on
/// the job clock (the system clock, which --debug-hooks lets a test move).
std::unique_ptr<jobs::JobRunner> start_jobs(const Setup& s, storage::Db& db, asio::io_context& io, daemon::Daemon& rigd,
                                            api::ApiContext& api, health::HealthService& health,
                                            const std::string& url) {
  auto offset = std::make_shared<std::chrono::seconds>(0);
  auto clock = [offset] {
    return std::chrono::floor<std::chrono::seconds>(std::chrono::system_clock::now()) + *offset;
  };
  const fs::path sweeps = s.bench_dir / "sweeps";
  const fs::path reports =
      !s.args.reports_dir.empty() ? fs::path(s.args.reports_dir) : fs::path(s.db_path).parent_path() / "reports";
  jobs::JobHost host;
  host.busy = [&rigd] { return rigd.busy_why(); };
  host.check = [&rigd, sweeps](const jobs::Job& j) -> Status {
    try {
      const auto sw = sweep::load_sweep((sweeps / j.sweep).string());
      const auto plan = sweep::plan(sw, rigd.bench(), "table", rigd.bench().stand.height_at_z_min_m);
      if (!plan.ok())
        return Error{Errc::kInvalidArgument, "sweep " + j.sweep + " cannot run here: " + plan.problems.front()};
    } catch (const std::exception& e) {
      return Error{Errc::kInvalidArgument, e.what()};
    }
    return ok_status();
  };
  host.start = [&rigd, &health, sweeps](const jobs::Job& j, std::optional<int64_t> resume,
                                        std::function<void(Result<int64_t>)> done) {
    sweep::Sweep sw;
    try {
      sw = sweep::load_sweep((sweeps / j.sweep).string());
    } catch (const std::exception& e) {
      return done(Error{Errc::kInvalidArgument, e.what()});
    }
    // A quarantined rig runs calibration sweeps only (an interrupted run is resumed regardless:
    // it started before the quarantine).
    if (auto why = health.refuses(sw.is_calibration()); why && !resume) return done(Error{Errc::kRejected, *why});
    daemon::SubmitOptions so;
    so.resume = resume.has_value();
    so.who = "job " + j.spec.name;
    rigd.submit(std::move(sw), so, [done](Result<nlohmann::json> r) {
      if (!r) return done(r.error());
      done(r.value().at("run").get<int64_t>());
    });
  };
  host.report = [&io, &readers = *s.readers, reports](int64_t run, std::function<void(nlohmann::json)> done) {
    api::write_run_reports(io, readers, run, reports, std::move(done));
  };
  host.judge = [&health](const jobs::Job& j, int64_t run, std::function<void(nlohmann::json)> done) {
    health.judge(j.spec.name, run, {j.baseline_run, j.baseline_first}, std::move(done));
  };
  host.origin = {{"bench", s.bench.id}, {"url", reachable_url(url)}};
  host.on_record = [&rigd](const jobs::HistoryEntry& h) {
    nlohmann::json d = {{"job", h.job}, {"kind", h.kind}, {"at", iso_utc(h.at)}, {"detail", h.detail}};
    d["due"] = h.due ? nlohmann::json(iso_utc(*h.due)) : nlohmann::json();
    d["run"] = h.run ? nlohmann::json(*h.run) : nlohmann::json();
    rigd.emit("job", d, h.detail.value("who", "rigd"));
  };
  auto runner = std::make_unique<jobs::JobRunner>(io, *s.writer, std::move(host), clock);
  const fs::path dir = !s.args.jobs_dir.empty() ? fs::path(s.args.jobs_dir) : s.bench_dir / "jobs";
  for (const auto& p : runner->load(db, dir)) log::get("jobs")->error("job file not loaded: {}", p);
  api.jobs = runner.get();
  api.set_job_clock = [offset, r = runner.get()](jobs::Instant t) {
    *offset = t - std::chrono::floor<std::chrono::seconds>(std::chrono::system_clock::now());
    r->poke();
  };
  rigd.on_lease_released = [r = runner.get()] { r->poke(); };
  return runner;
}

/// Calibration records: the bench's active one loaded, later records derived from calibration runs.
std::unique_ptr<calibration::CalibrationService> start_calibration(const Setup& s, storage::Db& db,
                                                                   asio::io_context& io, daemon::Daemon& rigd,
                                                                   api::ApiContext& api) {
  auto svc = std::make_unique<calibration::CalibrationService>(
      io, *s.writer, *s.readers, s.bench.id, [&rigd](const nlohmann::json& r) { rigd.set_calibration(r); },
      [&rigd](const nlohmann::json& d, const std::string& who) { rigd.emit("calibration", d, who); });
  svc->load(db);
  api.calibration = svc.get();
  return svc;
}

/// The services beside the daemon, on its io_context: calibration records, rescoring, rig health
/// and (serving with an API) the jobs.
struct Services {
  std::unique_ptr<calibration::CalibrationService> calibrations;
  std::unique_ptr<rescore::RescoreService> rescorer;
  std::unique_ptr<health::HealthService> health;
  std::unique_ptr<jobs::JobRunner> jobs;
};

/// Throws std::runtime_error when the stored state cannot be read.
Services start_services(const Setup& s, asio::io_context& io, daemon::Daemon& rigd, api::ApiContext& api,
                        bool with_jobs, const std::string& url) {
  auto emit = [&rigd](const char* kind) {
    return [&rigd, kind](const nlohmann::json& d, const std::string& who) { rigd.emit(kind, d, who); };
  };
  Services svc;
  svc.rescorer = std::make_unique<rescore::RescoreService>(io, *s.writer, *s.readers, emit("analysis"));
  api.rescore = svc.rescorer.get();
  svc.health = std::make_unique<health::HealthService>(io, *s.writer, *s.readers, s.bench.id, emit("health"));
  api.health = svc.health.get();
  // One read of the stored state at start-up: the active calibration, the rig's health, the jobs.
  auto db = storage::Db::open(s.db_path, true);
  if (!db) throw std::runtime_error(db.error().message);
  svc.calibrations = start_calibration(s, *db.value(), io, rigd, api);
  svc.health->load(*db.value());
  if (with_jobs) svc.jobs = start_jobs(s, *db.value(), io, rigd, api, *svc.health, url);
  return svc;
}

/// Every event to the log, the console (unless the journal is the record) and systemd's status.
void follow_events(daemon::Daemon& rigd, daemon::ServiceNotifier& notify,
                   std::optional<daemon::ConsoleReporter>& console, bool still_serving, const std::string& url) {
  rigd.subscribe([&notify, &console, still_serving, url](const daemon::Event& e) {
    daemon::log_event(e);
    if (console) console->on_event(e);
    const std::string ev = e.kind == "state" ? e.data.value("event", "") : "";
    const std::string run = e.data.value("run", nlohmann::json()).dump();
    if (ev == "started" || ev == "resumed") notify.status("running run " + run);
    if (ev != "finished" && ev != "aborted") return;
    notify.status("idle: run " + run + " " + ev);
    if (still_serving && console) {
      std::printf("still serving %s : plots of this run, new sweeps from the page (Ctrl-C stops)\n", url.c_str());
      std::fflush(stdout);
    }
  });
}

/// The daemon's life on the io_context: devices up, the API, a sweep for --run, until a signal
/// or (without --serve) the sweep's end. Returns the exit status.
int serve(Setup& s) {
  const auto logger = log::get("rigd");
  const bool serving = s.args.serve || s.args.modes() == 0;
  asio::io_context io;
  daemon::ServiceNotifier notify(io);
  daemon::Daemon rigd(io, s.bench, s.ep, *s.writer, s.sim.get());
  http::Router router;
  api::ApiContext api{io, rigd, *s.readers};
  std::string url, why;
  std::unique_ptr<http::Server> server = start_api(s, io, router, api, url, why);
  if (!why.empty()) return fail(why);

  Services svc;
  try {
    svc = start_services(s, io, rigd, api, serving && server, url);
  } catch (const std::exception& e) {
    return fail(std::string("the jobs: ") + e.what());
  }
  auto& job_runner = svc.jobs;
  auto& calibrations = svc.calibrations;
  int exit_code = 0;
  bool stopping = false;
  asio::signal_set signals(io, SIGINT, SIGTERM);
  auto stop = [&](const char* reason) {
    if (stopping) return;
    stopping = true;
    if (reason) logger->warn("{}: stopping", reason);
    notify.stopping(reason ? reason : "the sweep ended");
    if (job_runner) job_runner->stop();  // first: a job's run cut short stays open, resumed at the next start
    rigd.shutdown([&]() {
      if (server) server->stop();
      if (api.heartbeat) api.heartbeat->cancel();
      notify.stop_watchdog();
      signals.cancel();
      io.stop();
    });
  };
  // Asked to stop, a serving daemon has done its job (0: systemd's "stopped", not "failed"); a
  // --run whose sweep the signal cut short exits 2.
  signals.async_wait([&](boost::system::error_code ec, int sig) {
    if (!ec) {
      exit_code = s.args.modes() ? 2 : 0;
      stop(sig == SIGTERM ? "SIGTERM" : "SIGINT");
    }
  });
  // The console is for a terminal or a job's captured output; under systemd the log is the record.
  std::optional<daemon::ConsoleReporter> console;
  if (!log::stderr_is_journal()) console.emplace(stdout, s.db_path);
  follow_events(rigd, notify, console, serving && server, url);
  rigd.on_run_end = [&](int64_t run, int code) {
    if (job_runner) job_runner->run_ended(run, code);
    if (s.args.modes()) exit_code = code;  // a sweep submitted over the API is not rigd's outcome
    // A calibration run's record is derived and stored before a --run rigd stops.
    calibrations->run_ended(run, [&, serving] {
      if (!serving) stop(nullptr);
    });
  };
  rigd.bring_up();
  if (s.sweep) {
    daemon::SubmitOptions so;
    so.resume = !s.args.resume.empty();
    so.sim_operator = s.args.op == "sim";
    so.who = "rigd --run";
    so.controllable = server != nullptr;
    rigd.submit(*s.sweep, so, [&](Result<nlohmann::json> r) {
      if (r) return;
      logger->error("{}", r.error().message);
      exit_code = 2;
      if (!serving) stop(nullptr);
    });
  }
  // Only this thread keeps real time: the writer, readers and workers started above stay at
  // normal priority, and threads started later do not inherit it (SCHED_RESET_ON_FORK).
  const SchedOutcome sched = elevate_this_thread(s.bench.scheduling);
  rigd.set_scheduling(sched.summary);
  logger->info("I/O thread scheduling: {}", sched.summary);
  if (job_runner) job_runner->start();
  notify.ready(url.empty() ? "running (no API)" : "idle, serving " + url);
  io.run();
  // Late completions of the reader and writer threads are posted to this io_context: drain them
  // while it still exists (they are dropped with it, never run).
  s.readers.reset();
  s.writer->flush();
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  // A peer that goes away mid-write (an HTTP client, a serial device) is an error value, never a
  // signal that kills the daemon with the motors on.
  ::signal(SIGPIPE, SIG_IGN);
  Setup s;
  CLI::App app{"rigd: the batrig rig daemon (stand, motors, eval kit, mocap; sweeps; REST API and web page)", "rigd"};
  define_options(app, s.args);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ExtrasError&) {
    for (const auto& w : app.remaining())
      if (w.size() > 1 && w[0] == '-') return fail("unknown option '" + w + "' (see rigd --help)");
    return fail("unexpected argument '" + app.remaining().front() + "' (see rigd --help)");
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    return fail(std::string(e.what()) + " (see rigd --help)");
  }
  if (s.args.list_ports) return list_ports();
  if (!s.args.check_bench.empty()) s.args.bench = s.args.check_bench;
  if (const auto why = check_args(s.args); !why.empty()) return fail(why);
  log::Options lo;
  lo.levels = s.args.log_level;  // empty: $SPDLOG_LEVEL, else info
  lo.file = s.args.log_file;
  if (auto st = log::setup(lo); !st) return fail(st.error().message);
  int code = 0;
  if (auto done = load_config(s)) {
    code = *done;
  } else if (!s.args.check_bench.empty()) {
    code = check_bench_mode(s);
  } else if (auto why = open_resources(s); !why.empty()) {
    code = fail(why);
  } else if (auto dwhy = open_devices(s); !dwhy.empty()) {
    code = fail(dwhy);
  } else {
    code = serve(s);  // joins the reader threads and flushes the writer before its io_context goes
  }
  s = Setup{};  // devices and storage go before the logging thread
  log::shutdown();
  return code;
}
