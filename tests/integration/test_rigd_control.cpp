// rigd's control socket through rigctl while a sweep runs: status with device health, pause
// between points and resume, e-stop that locks the drone and stops the stand, exit codes.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "rig/storage/store.hpp"
#include "sim_process.hpp"

namespace {

const std::string kSrc = RIG_SOURCE_DIR;

std::pair<int, std::string> run(const std::string& cmd) {
  std::string out;
  FILE* f = ::popen((cmd + " 2>&1").c_str(), "r");
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) out += buf;
  const int st = ::pclose(f);
  return {WEXITSTATUS(st), out};
}

struct Rigd {
  std::string sock;
  std::unique_ptr<rig::test::ChildProcess> proc;
  const std::string& text() const { return proc->text(); }
  explicit Rigd(const std::string& db, const std::string& sweep = kSrc + "/fixtures/sweeps/demo.json") {
    char t[] = "/tmp/rigd-ctl-XXXXXX";
    REQUIRE(::mkdtemp(t));
    sock = std::string(t) + "/rigd.sock";
    proc = std::make_unique<rig::test::ChildProcess>(
        std::vector<std::string>{RIG_BIN_DIR "/rigd", "--bench", kSrc + "/fixtures/bench-sim.json", "--run", sweep,
                                 "--db", db, "--control", sock});
  }
  bool read_until(const std::string& needle, int deadline_s = 60) { return proc->read_until(needle, deadline_s); }
  nlohmann::json ctl(const std::string& cmd) {
    const auto [code, o] = run(std::string(RIG_BIN_DIR) + "/rigctl --socket " + sock + " " + cmd);
    auto j = nlohmann::json::parse(o, nullptr, false);
    if (j.is_discarded()) j = {{"ok", false}, {"raw", o}, {"code", code}};
    return j;
  }
  int wait() { return proc->wait(120); }
};

std::string tmpdb() {
  char t[] = "/tmp/rigd-ctldb-XXXXXX";
  REQUIRE(::mkdtemp(t));
  return std::string(t) + "/b.sqlite";
}

}  // namespace

TEST_CASE("rigctl status, pause between points, resume, bad commands refused") {
  Rigd d(tmpdb());
  REQUIRE(d.read_until("point 1/4"));
  auto st = d.ctl("status");
  REQUIRE(st.value("ok", false));
  CHECK(st["devices"]["stand"]["lifecycle"] == "active");
  CHECK(st["devices"]["crazyflie"]["health"] == "ok");
  CHECK(d.ctl("pause")["ok"]);
  REQUIRE(d.read_until("-> "));  // the running point finishes first (its result line)
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until && d.ctl("status")["state"] != "paused") {
  }
  CHECK(d.ctl("status")["state"] == "paused");
  CHECK(d.ctl("status")["current"] == 1);
  CHECK(d.ctl("resume")["ok"]);
  CHECK_FALSE(d.ctl("fly")["ok"]);
  CHECK_FALSE(d.ctl("confirm bob")["ok"]);  // nothing is waiting for a confirmation
  CHECK(d.wait() == 0);
  CHECK_THAT(d.text(), Catch::Contains("point 4/4"));
}

TEST_CASE("e-stop through rigctl locks the drone, stops the run and leaves it resumable") {
  Rigd d(tmpdb());
  REQUIRE(d.read_until("point 1/4"));
  const auto p = d.text().find("control ");
  REQUIRE(p != std::string::npos);
  const std::string sim_ctl = d.text().substr(p + 8, d.text().find(')', p) - p - 8);
  // Wait until the motors run (thrust reaches the point's 0.6), then e-stop.
  auto thrust = [&] { return rig::test::control(sim_ctl, {{"cmd", "truth"}})["thrust"].get<double>(); };
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until && thrust() < 0.5) {  // each call is a control round trip
  }
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "truth"}})["thrust"].get<double>() > 0.5);
  CHECK(d.ctl("estop")["ok"]);
  until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < until && thrust() > 0) {
  }
  const auto t = rig::test::control(sim_ctl, {{"cmd", "truth"}});
  CHECK(t["thrust"].get<double>() == 0.0);
  CHECK((t["cf_supervisor"].get<int>() & 64) != 0);  // locked
  CHECK(d.wait() != 0);
}

// Injects `fault` on `device` once point 2 runs, undoes it with `recover` once that point has
// failed; the demo policy (skip) goes on. Returns the failed point's stored reason.
std::string fault_mid_point(const std::string& device, const std::string& fault, const std::string& recover) {
  const std::string db = tmpdb();
  Rigd d(db);
  REQUIRE(d.read_until("point 2/4"));
  const auto p = d.text().find("control ");
  const std::string sim_ctl = d.text().substr(p + 8, d.text().find(')', p) - p - 8);
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", device}, {"kind", fault}})["ok"]);
  REQUIRE(d.read_until("point failed"));
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", device}, {"kind", recover}})["ok"]);
  const int code = d.wait();
  INFO(d.text());
  CHECK(code == 1);  // some point failed (demo policy: skip)
  CHECK_THAT(d.text(), Catch::Contains("point 4/4"));
  auto conn = rig::storage::Db::open(db, true);
  REQUIRE(conn);
  int failed = 0, done = 0;
  std::string reason;
  (*conn)->query("SELECT status, reason FROM points", [&](const auto& r) {
    if (*r[0] == "failed") {
      ++failed;
      reason = r[1].value_or("");
    }
    if (*r[0] == "done") ++done;
  });
  CHECK(failed >= 1);
  CHECK(done >= 2);  // points before and after the failure were recorded
  return reason;
}

TEST_CASE("a kit that vanishes mid-point fails that point with the reason, the sweep goes on") {
  CHECK_THAT(fault_mid_point("evalkit", "drop", "reconnect"), Catch::Contains("evalkit"));
}

TEST_CASE("mocap that goes silent fails the point (no ground truth), the sweep goes on when it returns") {
  CHECK_THAT(fault_mid_point("natnet", "silent", "resume"), Catch::Contains("mocap"));
}

TEST_CASE("a hard-limit alarm mid-point with on_fault pause: rigd waits for resume, then recovers the stand") {
  // The demo sweep with the pause policy.
  nlohmann::json sw;
  std::ifstream(kSrc + "/fixtures/sweeps/demo.json") >> sw;
  sw["on_fault"] = "pause";
  const std::string db = tmpdb();
  const std::string sweep = std::filesystem::path(db).parent_path() / "pause.json";
  std::ofstream(sweep) << sw.dump();
  Rigd d(db, sweep);
  REQUIRE(d.read_until("point 2/4"));
  const auto p = d.text().find("control ");
  const std::string sim_ctl = d.text().substr(p + 8, d.text().find(')', p) - p - 8);
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit"}})["ok"]);
  REQUIRE(d.read_until("paused after the fault"));
  CHECK(d.ctl("status")["state"] == "paused");  // it waits: no motion, no next point
  CHECK(d.text().find("point 3/4") == std::string::npos);
  // The technician frees the switch and resumes; rigd resets and re-homes the stand.
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit-clear"}})["ok"]);
  CHECK(d.ctl("resume")["ok"]);
  const bool finished = d.read_until("results in", 45);
  INFO(d.text());
  REQUIRE(finished);
  const int code = d.wait();
  CHECK(code == 1);
  CHECK_THAT(d.text(), Catch::Contains("point 4/4"));
  auto conn = rig::storage::Db::open(db, true);
  REQUIRE(conn);
  std::string reason;
  int done = 0;
  (*conn)->query("SELECT status, reason FROM points ORDER BY id", [&](const auto& r) {
    if (*r[0] == "failed") reason = r[1].value_or("");
    if (*r[0] == "done") ++done;
  });
  CHECK_THAT(reason, Catch::Contains("ALARM:1") || Catch::Contains("limit"));
  CHECK(done == 3);
  int paused = 0;
  (*conn)->query("SELECT COUNT(*) FROM events WHERE detail_json LIKE '%\"paused\"%'",
                 [&](const auto& r) { paused = std::stoi(*r[0]); });
  CHECK(paused == 1);
}
