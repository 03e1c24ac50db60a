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
// left resumable. Exit status (--run without --serve): 0 all points pass, 1 some point marginal
// or failed, 2 error or aborted.

#include <signal.h>
#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <set>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include "rig/api/api.hpp"
#include "rig/core/token_file.hpp"
#include "rig/daemon/console_reporter.hpp"
#include "rig/daemon/daemon.hpp"
#include "rig/daemon/sim_launcher.hpp"
#include "rig/http/server.hpp"
#include "rig/storage/reader_pool.hpp"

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

// Where the page, uPlot and the OpenAPI document are: --data-dir or $RIGD_DATA_DIR (an installed
// layout), else share/batrig beside this executable's prefix (installed), else the source tree
// when this is the build tree's rigd. Never the source tree for an installed rigd.
struct DataPaths {
  fs::path web, uplot, openapi;
};
std::optional<DataPaths> data_paths(const std::map<std::string, std::string>& opt) {
  const fs::path exe_dir = fs::canonical("/proc/self/exe").parent_path();
  fs::path dir = opt.count("--data-dir")        ? fs::path(opt.at("--data-dir"))
                 : std::getenv("RIGD_DATA_DIR") ? fs::path(std::getenv("RIGD_DATA_DIR"))
                                                : exe_dir.parent_path() / "share" / "batrig";
  if (fs::exists(dir / "openapi.json"))
    return DataPaths{dir / "web", dir / "web" / "vendor" / "uplot", dir / "openapi.json"};
  if (!opt.count("--data-dir") && !std::getenv("RIGD_DATA_DIR") && exe_dir == fs::path(RIG_BUILD_BIN_DIR)) {
    const fs::path src = RIG_SOURCE_DIR;
    return DataPaths{src / "web" / "public", src / "web" / "node_modules" / "uplot" / "dist",
                     src / "protocols" / "openapi.json"};
  }
  return std::nullopt;
}

/// "ADDR:PORT" (the port 0..65535; 0 picks a free one), or nullopt.
std::optional<std::pair<std::string, uint16_t>> listen_address(const std::string& s) {
  const auto colon = s.rfind(':');
  if (colon == std::string::npos) return std::nullopt;
  const auto port = whole_number(s.substr(colon + 1), 65535);
  if (!port) return std::nullopt;
  return std::pair{s.substr(0, colon), static_cast<uint16_t>(*port)};
}

const char* kUsage =
    "usage: rigd --bench FILE [--run SWEEP | --resume SWEEP | --dry-run SWEEP] [--serve]\n"
    "            [--db FILE] [--seed N] [--http ADDR:PORT | --no-http] [--token-file FILE]\n"
    "            [--operator sim|prompt] [--web DIR] [--data-dir DIR] [--attach READY_JSON]\n"
    "       rigd --list-ports          USB serial ports with VID:PID and serial numbers\n"
    "  --serve      keep serving after --run/--resume ends (the default without them)\n"
    "  --http       listen address (default: the bench's api.listen); port 0 picks a free one\n"
    "  --operator   simulated bench: who does changeovers for --run (default sim; prompt asks)\n"
    "  --attach     simulated bench: use a running rig-sim instead of starting one\n"
    "  --data-dir   the page and openapi.json (default: $RIGD_DATA_DIR, else ../share/batrig\n"
    "               beside this executable)\n"
    "  --debug-hooks  tests only: POST /api/v1/debug/stall blocks the I/O thread\n"
    "  --sched      elevated scheduling for the I/O thread and a launched rig-sim (default:\n"
    "               $RIG_SCHED, else the bench's scheduling, else fifo:10; falls back to nice -10\n"
    "               where not permitted)\n";

}  // namespace

int main(int argc, char** argv) {
  // A peer that goes away mid-write (an HTTP client, a serial device) is an error value, never a
  // signal that kills the daemon with the motors on.
  ::signal(SIGPIPE, SIG_IGN);
  std::map<std::string, std::string> opt;
  const std::set<std::string> valued = {"--bench",    "--run",   "--resume",  "--dry-run", "--db",
                                        "--seed",     "--http",  "--web",     "--attach",  "--token-file",
                                        "--operator", "--sched", "--data-dir"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    }
    if (a == "--list-ports") {
      for (const auto& p : transport::list_ports()) {
        std::printf("%-20s %-8s %04x:%04x %-22s %s %s\n", p.path.c_str(), p.transport.c_str(), p.vid < 0 ? 0 : p.vid,
                    p.pid < 0 ? 0 : p.pid, p.serial.c_str(), p.manufacturer.c_str(), p.description.c_str());
      }
      return 0;
    }
    if (a == "--serve" || a == "--no-http" || a == "--debug-hooks") {
      opt[a] = "1";
      continue;
    }
    if (!valued.count(a)) return fail("unknown option '" + a + "' (see rigd --help)");
    if (i + 1 >= argc) return fail("option " + a + " needs a value");
    opt[a] = argv[++i];
  }
  if (!opt.count("--bench")) return fail("--bench FILE is required");
  if (opt.count("--seed") && !whole_number(opt["--seed"], UINT64_MAX))
    return fail("--seed must be a whole number >= 0, not '" + opt["--seed"] + "'");
  if (opt.count("--http") && !listen_address(opt["--http"]))
    return fail("--http must be ADDR:PORT with a port in 0..65535, not '" + opt["--http"] + "'");
  const int modes = static_cast<int>(opt.count("--run") + opt.count("--resume") + opt.count("--dry-run"));
  if (modes > 1) return fail("give at most one of --run, --resume, --dry-run");
  const bool serve = opt.count("--serve") || modes == 0;
  if (serve && opt.count("--no-http")) return fail("--serve needs the HTTP API (drop --no-http)");
  const std::string op = opt.count("--operator") ? opt["--operator"] : "sim";
  if (op != "sim" && op != "prompt") return fail("--operator must be sim or prompt");

  sweep::Bench bench;
  std::optional<sweep::Sweep> sw;
  try {
    bench = sweep::load_bench(opt["--bench"]);
    for (const char* m : {"--run", "--resume", "--dry-run"})
      if (opt.count(m)) sw = sweep::load_sweep(opt[m]);
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  if (auto s = resolve_sched(opt.count("--sched") ? &opt["--sched"] : nullptr, bench.scheduling); s) {
    bench.scheduling = s.value();
  } else {
    return fail(s.error().message);
  }
  const fs::path bench_dir = fs::path(opt["--bench"]).parent_path();
  if (sw) {
    const auto plan = sweep::plan(*sw, bench, "table", bench.stand.height_at_z_min_m);
    std::printf("sweep '%s' on bench '%s': %zu points, %zu changeovers, about %.0f s\n", sw->name.c_str(),
                bench.id.c_str(), plan.order.size(), plan.changeovers.size(), plan.duration_s);
    for (const auto& pr : plan.problems) std::fprintf(stderr, "rigd: %s\n", pr.c_str());
    if (!plan.ok()) return fail("the sweep cannot run on this bench (see above); nothing moved");
    if (opt.count("--dry-run")) {
      std::cout << plan.to_json().dump(2) << "\n";
      return 0;
    }
  }

  std::optional<DataPaths> data;
  if (!opt.count("--no-http")) {
    data = data_paths(opt);
    if (!data)
      return fail("cannot find batrig's data (the web page, openapi.json) in " +
                  (fs::canonical("/proc/self/exe").parent_path().parent_path() / "share" / "batrig").string() +
                  ": give --data-dir DIR");
  }

  // API token: --token-file, the bench's token_file (relative to the bench file) or inline token.
  std::string token = bench.api.token;
  const std::string token_file = opt.count("--token-file")      ? opt["--token-file"]
                                 : bench.api.token_file.empty() ? ""
                                                                : (bench_dir / bench.api.token_file).string();
  if (!token_file.empty()) {
    auto t = read_token_file(token_file);
    if (!t || t.value().size() < 16)
      return fail("cannot read an API token of at least 16 characters from " + token_file);
    token = t.value();
  }

  const std::string db_path = opt.count("--db") ? opt["--db"] : bench.database;
  if (auto dir = fs::path(db_path).parent_path(); !dir.empty()) fs::create_directories(dir);
  auto w = storage::Writer::open(db_path);
  if (!w) return fail(w.error().message);
  std::unique_ptr<storage::Writer> writer = std::move(w.value());
  auto rp = storage::ReaderPool::open(db_path, 2);
  if (!rp) return fail(rp.error().message);
  std::unique_ptr<storage::ReaderPool> readers = std::move(rp.value());

  daemon::Endpoints ep{bench.stand.port.path, bench.kit.port.path, bench.mocap.address, bench.drone.link};
  std::unique_ptr<daemon::SimLauncher> sim;
  if (bench.simulated) {
    sim = std::make_unique<daemon::SimLauncher>();
    char tmpl[] = "/tmp/rigd-sim.XXXXXX";
    const std::string run_dir = ::mkdtemp(tmpl);
    const std::string sim_bin = (fs::canonical("/proc/self/exe").parent_path() / "rig-sim").string();
    const std::string sim_cfg = (bench_dir / bench.sim_config).string();
    if (opt.count("--attach")) {
      if (auto s = sim->attach(opt["--attach"]); !s) return fail(s.error().message);
    } else if (auto s = sim->start(sim_bin, sim_cfg, opt.count("--seed") ? *whole_number(opt["--seed"], UINT64_MAX) : 1,
                                   run_dir, bench.scheduling);
               !s) {
      return fail(s.error().message);
    }
    std::printf("simulated rig up (rig-sim pid %d, control %s)\n", sim->pid(),
                sim->ready().value("control", "").c_str());
    for (std::string* e : {&ep.stand, &ep.kit, &ep.mocap, &ep.drone}) {
      if (auto v = sim->resolve(*e)) *e = v.value();
    }
  } else {
    const auto ports = transport::list_ports();
    auto sp = transport::resolve_port(bench.stand.port, ports);
    auto kp = transport::resolve_port(bench.kit.port, ports);
    if (!sp) return fail("stand: " + sp.error().message);
    if (!kp) return fail("evalkit: " + kp.error().message);
    ep.stand = *sp;
    ep.kit = *kp;
  }

  asio::io_context io;
  daemon::Daemon rigd(io, bench, ep, *writer, sim.get());

  http::Router router;
  api::ApiContext api{io, rigd, *readers};
  api.sweeps_dir = bench_dir / "sweeps";
  api.debug_hooks = opt.count("--debug-hooks") > 0;
  api.openapi = data ? data->openapi : fs::path();
  std::unique_ptr<http::Server> server;
  std::string bound_address;
  if (!opt.count("--no-http")) {
    http::ServerConfig hc;
    const std::string listen = opt.count("--http") ? opt["--http"] : bench.api.listen;
    const auto addr = listen_address(listen);
    if (!addr) return fail("api.listen must be ADDR:PORT with a port in 0..65535, not '" + listen + "'");
    hc.address = addr->first;
    bound_address = hc.address;
    hc.port = addr->second;
    hc.token = token;
    hc.protect_reads = bench.api.protect_reads;
    hc.protect_monitoring = bench.api.protect_monitoring;
    hc.cors_origin = bench.api.cors_origin;
    // --web: a source-tree web/ (development of the page).
    const fs::path page = opt.count("--web") ? fs::path(opt["--web"]) / "public" : data->web;
    const fs::path uplot =
        opt.count("--web") ? fs::path(opt["--web"]) / "node_modules" / "uplot" / "dist" : data->uplot;
    hc.static_roots = {{"/", page}, {"/vendor/uplot/", uplot}};
    api::add_api_routes(router, api);
    server = std::make_unique<http::Server>(io, hc, router);
    api.server = server.get();
    if (auto s = server->start(); !s) return fail(s.error().message);
    std::printf("rigd: listening on http://%s:%u/ (web page and /api/v1)\n", hc.address.c_str(), server->port());
    std::fflush(stdout);
  }

  int exit_code = 0;
  bool stopping = false;
  asio::signal_set signals(io, SIGINT, SIGTERM);
  auto stop = [&](const char* why) {
    if (stopping) return;
    stopping = true;
    if (why) std::fprintf(stderr, "rigd: %s: stopping\n", why);
    rigd.shutdown([&]() {
      if (server) server->stop();
      if (api.heartbeat) api.heartbeat->cancel();
      signals.cancel();
      io.stop();
    });
  };
  signals.async_wait([&](boost::system::error_code ec, int) {
    if (!ec) {
      exit_code = 2;
      stop("signal");
    }
  });
  daemon::ConsoleReporter console(stdout, stderr, db_path);
  rigd.subscribe([&](const daemon::Event& e) {
    console.on_event(e);
    if (e.kind == "state" && (e.data.value("event", "") == "finished" || e.data.value("event", "") == "aborted")) {
      if (serve && server) {
        std::printf("still serving http://%s:%u/ : plots of this run, new sweeps from the page (Ctrl-C stops)\n",
                    bound_address.c_str(), server->port());
      }
      std::fflush(stdout);
    }
  });
  rigd.on_run_end = [&](int64_t, int code) {
    exit_code = code;
    if (!serve) asio::post(io, [&] { stop(nullptr); });
  };
  rigd.bring_up();
  if (sw) {
    daemon::SubmitOptions so;
    so.resume = opt.count("--resume") > 0;
    so.sim_operator = op == "sim";
    so.who = "rigd --run";
    so.controllable = server != nullptr;
    rigd.submit(*sw, so, [&](Result<nlohmann::json> r) {
      if (r) return;
      std::fprintf(stderr, "rigd: %s\n", r.error().message.c_str());
      exit_code = 2;
      if (!serve) stop(nullptr);
    });
  }
  // Only this thread keeps real time: the writer, readers and workers started above stay at
  // normal priority, and threads started later do not inherit it (SCHED_RESET_ON_FORK).
  const SchedOutcome sched = elevate_this_thread(bench.scheduling);
  rigd.set_scheduling(sched.summary);
  std::fprintf(stderr, "rigd: I/O thread scheduling: %s\n", sched.summary.c_str());
  io.run();
  readers.reset();  // joins the reader threads (their late replies go to the stopped io_context)
  writer->flush();
  return exit_code;
}
