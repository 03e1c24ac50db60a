// Steering a running sweep through rigd's API (and rigctl): status with device health, pause
// between points and resume, e-stop that locks the drone and stops the stand, faults mid-point
// with each on_fault policy, exit codes.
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
#include "rigd_process.hpp"
#include "sim_process.hpp"

namespace {

const std::string kSrc = RIG_SOURCE_DIR;
using rig::test::Rigd;
using rig::test::temp_db;

Rigd run_demo(const std::string& db, const std::string& sweep = kSrc + "/fixtures/sweeps/demo.json") {
  return Rigd({"--run", sweep, "--db", db});
}

}  // namespace

TEST_CASE("rigctl status, pause between points, resume, bad commands refused") {
  auto d = run_demo(temp_db());
  REQUIRE(d.read_until("point 1/4"));
  auto st = d.api("GET", "/api/v1/status");
  REQUIRE(st.status == 200);
  CHECK(st.body["devices"]["stand"]["lifecycle"] == "active");
  CHECK(st.body["devices"]["crazyflie"]["health"] == "ok");
  const auto [code, out] = d.rigctl("status");
  CHECK(code == 0);
  CHECK_THAT(out, Catch::Contains("stand") && Catch::Contains("run "));
  CHECK(d.rigctl("pause").first == 0);
  REQUIRE(d.read_until("-> "));  // the running point finishes first (its result line)
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until && d.api("GET", "/api/v1/status").body["state"] != "paused") {
  }
  st = d.api("GET", "/api/v1/status");
  CHECK(st.body["state"] == "paused");
  CHECK(st.body["run"]["current"] == 1);
  CHECK(d.rigctl("resume").first == 0);
  CHECK(d.api("POST", "/api/v1/fly", nlohmann::json::object()).status == 404);
  const auto [ccode, cout] = d.rigctl("confirm bob");  // nothing is waiting for a confirmation
  CHECK(ccode == 2);
  CHECK_THAT(cout, Catch::Contains("no changeover is waiting"));
  CHECK(d.wait() == 0);
  CHECK_THAT(d.text(), Catch::Contains("point 4/4"));
}

TEST_CASE("e-stop through rigctl locks the drone, stops the run and leaves it resumable") {
  auto d = run_demo(temp_db());
  REQUIRE(d.read_until("point 1/4"));
  const std::string sim_ctl = d.sim_control();
  // Wait until the motors run (thrust reaches the point's 0.6), then e-stop.
  auto thrust = [&] { return rig::test::control(sim_ctl, {{"cmd", "truth"}})["thrust"].get<double>(); };
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until && thrust() < 0.5) {  // each call is a control round trip
  }
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "truth"}})["thrust"].get<double>() > 0.5);
  CHECK(d.rigctl("estop").first == 0);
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
  const std::string db = temp_db();
  auto d = run_demo(db);
  REQUIRE(d.read_until("point 2/4"));
  const std::string sim_ctl = d.sim_control();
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
  const std::string db = temp_db();
  const std::string sweep = std::filesystem::path(db).parent_path() / "pause.json";
  std::ofstream(sweep) << sw.dump();
  auto d = run_demo(db, sweep);
  REQUIRE(d.read_until("point 2/4"));
  const std::string sim_ctl = d.sim_control();
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit"}})["ok"]);
  REQUIRE(d.read_until("paused after the fault"));
  CHECK(d.api("GET", "/api/v1/status").body["state"] == "paused");  // it waits: no motion, no next point
  CHECK(d.text().find("point 3/4") == std::string::npos);
  // The technician frees the switch and resumes; rigd resets and re-homes the stand.
  REQUIRE(rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit-clear"}})["ok"]);
  CHECK(d.api("POST", "/api/v1/sweep/resume", nlohmann::json::object()).status == 200);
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
