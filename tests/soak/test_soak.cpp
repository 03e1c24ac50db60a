// The chaos soak (scripts/soak [MINUTES], docs/hardening.md §4): sweeps back to back on the
// simulated rig while faults of every kind arrive from rig-sim's control channel at random
// times, random API traffic (valid and not) runs beside them, and rigd is now and then killed
// with SIGKILL and started again, resuming its run. Invariants, checked as it goes and at the end:
//   - no committed point lost or duplicated: every point row seen before a kill is there after
//     it, unchanged, and each (run, index) is stored once;
//   - every failed point has a reason;
//   - motors off within 1 s of every fault that demands it (the stand's limit alarm, reboot or
//     disappearance while the motors run), in rig-sim's own time;
//   - no 5xx from the API except 503 (documented: the query queue is full);
//   - PRAGMA integrity_check is ok;
//   - rigd's resident set and open files stay flat (growth from 20 s after each start to the end
//     under kRssGrowthKb and kFdGrowth).
// RIG_SOAK_MINUTES sets the duration (default 1), RIG_SOAK_SEED the random seed (default: the
// clock, printed). The figures are printed at the end as "soak: ..." lines.
#include <catch2/catch.hpp>

#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <thread>

#include "db_rows.hpp"
#include "proc_stats.hpp"
#include "rig/storage/store.hpp"
#include "rigd_process.hpp"
#include "sim_process.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr long kRssGrowthKb = 48 * 1024;
constexpr int kFdGrowth = 8;
constexpr double kMotorsOffS = 1.0;

struct Fault {
  std::string device, kind;
  nlohmann::json params;
  std::string clear;        ///< the kind that ends it ("" ends on its own)
  bool motors_off = false;  ///< rigd must stop the motors within 1 s if they run
};

// Every fault kind rig-sim's control socket offers (docs/protocols.md §7) but the ones that need a
// person afterwards: a Crazyflie link lost beyond its watchdog locks the drone until it reboots.
const std::vector<Fault> kFaults = {
    {"stand", "limit", {}, "limit-clear", true},
    {"stand", "stall", {}, "unstall", false},
    {"stand", "garbage", {{"bytes", 24}}, "", false},
    {"stand", "drop", {}, "reconnect", true},
    {"stand", "reboot", {}, "", true},
    {"stand", "homing-fail", {}, "", false},
    {"evalkit", "no-echo", {{"sensor", 1}}, "clear", false},
    {"evalkit", "saturate", {{"sensor", 0}}, "clear", false},
    {"evalkit", "garbage", {{"bytes", 48}}, "", false},
    {"evalkit", "drop-records", {{"count", 5}}, "", false},
    {"evalkit", "lag", {{"ms", 300}}, "clear", false},
    {"evalkit", "stall", {}, "unstall", false},
    {"evalkit", "drop", {}, "reconnect", false},
    {"evalkit", "drift", {{"sensor", 1}, {"rad", 0.2}}, "clear", false},
    {"natnet", "dropout", {{"ms", 400}}, "", false},
    {"natnet", "silent", {}, "resume", false},
    {"crazyflie", "link-loss", {{"ms", 400}}, "", false},
    {"crazyflie", "drop", {}, "reconnect", false},
};

// The soak's sweep: the demo's two surfaces and heights, with the motors off and on, so that
// rigd can be killed while its motors are off (killed with them on, the firmware's watchdog
// locks the drone until someone reboots it: a person's job, not the soak's).
nlohmann::json soak_sweep() {
  nlohmann::json sw;
  std::ifstream(RIG_SOURCE_DIR "/fixtures/sweeps/demo.json") >> sw;
  sw["name"] = "soak";
  sw["axes"]["thrust"] = {0.0, 0.6};
  return sw;
}

struct Figures {
  int runs = 0, kills = 0, requests = 0, refused_4xx = 0, busy_503 = 0;
  std::map<std::string, int> faults;
  std::vector<std::pair<double, std::string>> motors_off_s;  ///< delay, fault
  std::vector<std::string> violations;
};

class Soak {
 public:
  Soak(uint64_t seed, double minutes)
      : rng_(seed),
        deadline_(Clock::now() +
                  std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(minutes * 60))),
        db_(rig::test::temp_db()) {}

  void run() {
    start_rigd(false);
    auto next_fault = after(2, 6), next_kill = after(25, 50), next_request = after(0.05, 0.3);
    auto next_aimed = after(10, 20);
    while (Clock::now() < deadline_) {
      keep_running();
      clear_due();
      if (Clock::now() > next_fault) {
        inject(false);
        next_fault = after(3, 9);
      } else if (Clock::now() > next_aimed && !motors_off()) {
        // The motors run for a few seconds of each point, so faults at random times seldom find
        // them running: every 20-40 s one that must stop them is aimed at a point with them on.
        inject(true);
        next_aimed = after(20, 40);
        next_fault = after(3, 9);
      }
      if (Clock::now() > next_request) {
        request();
        next_request = after(0.05, 0.3);
      }
      if (Clock::now() > next_kill && motors_off()) {
        kill_and_restart();
        next_kill = after(25, 50);
      }
      sample_resources();
      rigd_->drain();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the schedule's tick, not a wait
    }
    finish();
  }

  const Figures& figures() const { return f_; }
  std::string log_path() const { return std::filesystem::path(db_).parent_path() / "rigd.log"; }
  long rss_first_kb = 0, rss_last_kb = 0;
  int fd_first = 0, fd_last = 0;

 private:
  Clock::time_point after(double lo, double hi) {
    return Clock::now() + std::chrono::duration_cast<Clock::duration>(
                              std::chrono::duration<double>(std::uniform_real_distribution<>(lo, hi)(rng_)));
  }
  nlohmann::json control(const nlohmann::json& req) { return rig::test::control(sim_.path("control"), req); }
  double sim_now() { return control({{"cmd", "truth"}}).value("t", 0.0); }
  bool motors_off() { return control({{"cmd", "truth"}}).value("thrust", 1.0) == 0.0; }

  void start_rigd(bool resume) {
    rigd_ = std::make_unique<rig::test::Rigd>(std::vector<std::string>{
        "--serve", "--db", db_, "--attach", sim_.path("run_dir") + "/ready.json", "--log-file", log_path()});
    started_ = Clock::now();
    if (resume) submit(true);
  }

  void submit(bool resume) {
    nlohmann::json body = {{"sweep", soak_sweep()}, {"operator", "sim"}, {"who", "soak"}};
    if (resume) body["resume"] = true;
    const auto r = rigd_->api("POST", "/api/v1/runs", body);
    if (r.status == 201 || r.status == 200) ++f_.runs;
  }

  // A sweep always runs; one paused after a fault is resumed.
  void keep_running() {
    const auto st = rigd_->api("GET", "/api/v1/status");
    count(st.status);
    if (st.status != 200 || !st.body.is_object()) return;
    const auto run = st.body.value("run", nlohmann::json::object());
    if (st.body.value("state", "") == "paused") rigd_->api("POST", "/api/v1/sweep/resume", nlohmann::json::object());
    if (!run.value("running", false)) {
      if (Clock::now() > next_submit_) {  // a refused submission (devices coming back) is tried again later
        submit(false);
        next_submit_ = after(1, 2);
      }
    }
  }

  // A random fault; while the motors run, a third of them (all when aimed) are ones that must
  // stop the motors.
  const Fault& pick(bool spinning, bool aimed) {
    std::vector<const Fault*> from;
    const bool stopping = spinning && (aimed || std::uniform_real_distribution<>(0, 1)(rng_) < 1.0 / 3);
    for (const Fault& f : kFaults)
      if (!stopping || f.motors_off) from.push_back(&f);
    return *from[std::uniform_int_distribution<std::size_t>(0, from.size() - 1)(rng_)];
  }

  void inject(bool aimed) {
    const auto truth = control({{"cmd", "truth"}});
    const double t0 = truth.value("t", 0.0);
    const bool spinning = truth.value("thrust", 0.0) > 0;
    const Fault& fault = pick(spinning, aimed);
    nlohmann::json req = fault.params.is_object() ? fault.params : nlohmann::json::object();
    req["cmd"] = "fault";
    req["device"] = fault.device;
    req["kind"] = fault.kind;
    const auto reply = control(req);
    if (!reply.value("ok", false)) f_.violations.push_back("rig-sim refused " + req.dump() + ": " + reply.dump());
    ++f_.faults[fault.device + " " + fault.kind];
    // From the sim time the fault took effect (the stand's reply says), not from when it was sent.
    if (fault.motors_off && spinning) watch_motors(fault, reply.value("t", t0));
    if (!fault.clear.empty()) clears_.push_back({after(0.3, 2.5), &fault});
  }

  // Faults that need their end: cleared at their time.
  void clear_due() {
    for (auto it = clears_.begin(); it != clears_.end();) {
      if (Clock::now() < it->first) {
        ++it;
        continue;
      }
      control({{"cmd", "fault"}, {"device", it->second->device}, {"kind", it->second->clear}});
      it = clears_.erase(it);
    }
  }

  // Polls rig-sim's truth until the thrust is 0; the delay is in rig-sim's time, to the moment the
  // motors stopped (motors_stopped_t), so a soak process the scheduler kept waiting does not
  // lengthen it (it did: 1.42 s measured on a loaded machine).
  void watch_motors(const Fault& fault, double t0) {
    const auto until = Clock::now() + std::chrono::seconds(10);
    while (Clock::now() < until) {
      const auto t = control({{"cmd", "truth"}});
      if (t.value("thrust", 1.0) == 0.0) {
        const double stopped = t.value("motors_stopped_t", -1.0);
        const double dt = (stopped >= t0 ? stopped : t.value("t", t0)) - t0;
        f_.motors_off_s.emplace_back(dt, fault.device + " " + fault.kind);
        if (dt > kMotorsOffS)
          f_.violations.push_back(fault.device + " " + fault.kind + ": motors off after " + std::to_string(dt) + " s");
        return;
      }
    }
    f_.violations.push_back(fault.device + " " + fault.kind + ": the motors still ran 10 s later");
  }

  // One request from a mix of reads, pages, exports, commands and bad requests.
  void request() {
    static const std::vector<std::pair<std::string, std::string>> kReads = {
        {"GET", "/api/v1/status"},
        {"GET", "/api/v1/runs?limit=5"},
        {"GET", "/api/v1/runs/1"},
        {"GET", "/api/v1/runs/1/events"},
        {"GET", "/api/v1/points/1/series?max_points=200"},
        {"GET", "/api/v1/points/1/pulses/0"},
        {"GET", "/api/v1/runs/1/export?format=csv"},
        {"GET", "/api/v1/health"},
        {"GET", "/api/v1/jobs"},
        {"GET", "/api/v1/calibrations"},
        {"GET", "/metrics"},
        {"GET", "/healthz"},
        {"GET", "/api/v1/runs?limit=abc"},   // 400
        {"GET", "/api/v1/runs/999999"},      // 404
        {"GET", "/api/v1/nowhere"},          // 404
        {"DELETE", "/api/v1/status"},        // 405
        {"POST", "/api/v1/sweep/pause"},     // 200 or 409
        {"POST", "/api/v1/sweep/resume"},    // 200 or 409
        {"POST", "/api/v1/runs"},            // 400: no body
        {"POST", "/api/v1/prompt/confirm"},  // 409: nothing to confirm
        {"POST", "/api/v1/runs/1/rescore"},  // 201, 409 or 400
    };
    const auto& [method, target] = kReads[std::uniform_int_distribution<std::size_t>(0, kReads.size() - 1)(rng_)];
    const nlohmann::json body = method == "POST" ? nlohmann::json::object() : nlohmann::json();
    count(rigd_->api(method, target, body).status, method + " " + target);
  }

  void count(int status, const std::string& what = "GET /api/v1/status") {
    ++f_.requests;
    if (status >= 400 && status < 500) ++f_.refused_4xx;
    if (status == 503) ++f_.busy_503;
    if (status >= 500 && status != 503) f_.violations.push_back(what + " answered " + std::to_string(status));
    if (status == 0) f_.violations.push_back(what + ": no answer (connection failed)");
  }

  // The points committed so far: (run, idx) -> (id, status).
  std::map<std::pair<int, int>, std::pair<int, std::string>> committed() {
    std::map<std::pair<int, int>, std::pair<int, std::string>> out;
    auto db = rig::storage::Db::open(db_, true);
    if (!db) return out;
    rig::test::query(**db, "SELECT run_id, idx, id, status FROM points WHERE status != 'recording'",
                     [&](const auto& r) {
                       out[{std::stoi(*r[0]), std::stoi(*r[1])}] = {std::stoi(*r[2]), *r[3]};
                     });
    return out;
  }

  // Every point committed so far must still be there as it was: the same row (a re-recorded
  // point would get a new id from INSERT OR REPLACE) with the same status. Run at each kill, just
  // after each restart and at the end, against every point seen at any earlier check.
  void check_committed(const char* when) {
    const auto now = committed();
    for (const auto& [key, row] : seen_) {
      const auto it = now.find(key);
      if (it == now.end() || it->second != row)
        f_.violations.push_back("point " + std::to_string(key.second) + " of run " + std::to_string(key.first) +
                                " (id " + std::to_string(row.first) + ", " + row.second + ") " +
                                (it == now.end() ? "vanished" : "was stored again or changed") + " " + when);
    }
    for (const auto& [key, row] : now) seen_.try_emplace(key, row);
  }

  void kill_and_restart() {
    check_committed("before a kill");
    ::kill(rigd_->pid(), SIGKILL);
    rigd_->wait(10);
    ++f_.kills;
    start_rigd(true);
    check_committed("across a kill");
  }

  // rigd's resident set and open files, from a baseline once it has warmed up (its caches,
  // SQLite's page cache and the reader threads exist after its first points).
  void sample_resources() {
    if (Clock::now() - started_ < std::chrono::seconds(20)) return;
    const int pid = rigd_->pid();
    long rss = rig::test::rss_kb(pid);
    int fds = 0;
    std::error_code ec;
    for (auto it = std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/fd", ec);
         !ec && it != std::filesystem::directory_iterator(); ++it)
      ++fds;
    if (rss_first_kb == 0 || pid != watched_pid_) {  // a new rigd: a new baseline
      watched_pid_ = pid;
      rss_first_kb = rss;
      fd_first = fds;
    }
    rss_last_kb = rss;
    fd_last = fds;
    if (rss - rss_first_kb > kRssGrowthKb)
      violation_once("rss", "rigd's resident set grew by " + std::to_string(rss - rss_first_kb) + " kB");
    if (fds - fd_first > kFdGrowth)
      violation_once("fd", "rigd's open files grew from " + std::to_string(fd_first) + " to " + std::to_string(fds));
  }
  void violation_once(const std::string& key, const std::string& what) {
    if (reported_.insert(key).second) f_.violations.push_back(what);
  }

  void finish() {
    for (auto& c : clears_) c.first = Clock::now();
    clear_due();
    check_committed("by the end");
    auto db = rig::storage::Db::open(db_, true);
    REQUIRE(db);
    rig::test::query(
        **db, "SELECT run_id, idx FROM points WHERE status = 'failed' AND (reason IS NULL OR reason = '')",
        [&](const auto& r) { f_.violations.push_back("failed point without a reason: run " + *r[0] + " #" + *r[1]); });
    std::string check;
    rig::test::query(**db, "PRAGMA integrity_check", [&](const auto& r) { check = *r[0]; });
    if (check != "ok") f_.violations.push_back("integrity_check: " + check);
    rig::test::query(**db, "SELECT status, COUNT(*) FROM points GROUP BY status",
                     [&](const auto& r) { points_[*r[0]] = std::stoi(*r[1]); });
    std::printf("soak: rigd's log (every incarnation): %s\n", log_path().c_str());
  }

 public:
  std::map<std::string, int> points_;

 private:
  std::mt19937_64 rng_;
  Clock::time_point deadline_;
  std::string db_;
  rig::test::SimProcess sim_{RIG_SOURCE_DIR "/fixtures/sim.json"};
  std::unique_ptr<rig::test::Rigd> rigd_;
  std::map<std::pair<int, int>, std::pair<int, std::string>> seen_;  ///< (run, idx) -> (id, status)
  Clock::time_point started_{};
  int watched_pid_ = 0;
  std::set<std::string> reported_;
  std::vector<std::pair<Clock::time_point, const Fault*>> clears_;
  Clock::time_point next_submit_{};
  Figures f_;
};

double env_number(const char* name, double def) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtod(v, nullptr) : def;
}

}  // namespace

TEST_CASE("chaos soak: faults, API traffic and kill -9 beside back-to-back sweeps keep every invariant") {
  const double minutes = env_number("RIG_SOAK_MINUTES", 1);
  const auto seed = static_cast<uint64_t>(
      env_number("RIG_SOAK_SEED", static_cast<double>(Clock::now().time_since_epoch().count() % 1000000)));
  std::printf("soak: %.1f min, seed %llu (RIG_SOAK_SEED repeats it)\n", minutes, static_cast<unsigned long long>(seed));
  Soak soak(seed, minutes);
  soak.run();
  const Figures& f = soak.figures();
  std::string faults;
  int n_faults = 0;
  for (const auto& [k, n] : f.faults) {
    faults += (faults.empty() ? "" : ", ") + k + " " + std::to_string(n);
    n_faults += n;
  }
  std::pair<double, std::string> worst{0, "none"};
  for (const auto& m : f.motors_off_s) worst = std::max(worst, m);
  std::printf("soak: %d runs started, %d kill -9 and resume, %d faults (%s)\n", f.runs, f.kills, n_faults,
              faults.c_str());
  std::printf("soak: points done %d, failed %d, invalid %d\n", soak.points_["done"], soak.points_["failed"],
              soak.points_["invalid"]);
  std::printf("soak: %d API requests (%d refused 4xx, %d busy 503)\n", f.requests, f.refused_4xx, f.busy_503);
  std::printf("soak: motors off after %zu motor-stopping faults, worst %.3f s (%s; bound %.1f s)\n",
              f.motors_off_s.size(), worst.first, worst.second.c_str(), kMotorsOffS);
  std::printf("soak: rigd RSS %ld -> %ld kB, open files %d -> %d (last rigd, from 20 s after its start)\n",
              soak.rss_first_kb, soak.rss_last_kb, soak.fd_first, soak.fd_last);
  std::printf("soak: %zu invariant violations\n", f.violations.size());
  for (const auto& v : f.violations) std::printf("soak: VIOLATION %s\n", v.c_str());
  CHECK(f.violations.empty());
  CHECK(soak.points_["done"] > 0);
}
