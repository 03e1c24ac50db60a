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
#include <functional>
#include <map>
#include <memory>

#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "db_rows.hpp"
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

// The demo sweep as `edit` changes it, written beside the database as `name`; returns its path.
std::string demo_variant(const std::string& db, const std::string& name,
                         const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json sw;
  std::ifstream(kSrc + "/fixtures/sweeps/demo.json") >> sw;
  edit(sw);
  const std::string path = std::filesystem::path(db).parent_path() / name;
  std::ofstream(path) << sw.dump();
  return path;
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
  // The running point finishes first (done, invalid or failed: its event says which).
  REQUIRE(d.wait_event("point", [](const nlohmann::json& e) { return e.value("point", -1) == 0; }));
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until && d.api("GET", "/api/v1/status").body["state"] != "paused") {
  }
  st = d.api("GET", "/api/v1/status");
  CHECK(st.body["state"] == "paused");
  CHECK(st.body["run"]["current"] == 1);
  CHECK(d.rigctl("resume").first == 0);
  CHECK(d.api("POST", "/api/v1/fly", nlohmann::json::object()).status == 404);
  const auto [ccode, cout] = d.rigctl("confirm bob");  // nothing is waiting for a confirmation
  CHECK(ccode == 4);                                   // refused by rigd (409)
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

// One fault of the simulator's control channel, injected while point 2 records (after its
// first leg), undone (if it can be) once that point has ended; the demo policy (skip) goes on.
struct Fault {
  std::string device, kind;
  nlohmann::json extra;
  std::string recover;
  std::string expect;  ///< failed point: its stored reason contains this; "verdict:fail": done but graded fail
};

// Injects a fault through the simulator's control channel once the second point has recorded its
// first leg (synchronised on rigd's progress event).
void inject_mid_point2(const Rigd& d, const nlohmann::json& fault) {
  REQUIRE(d.wait_event("progress",
                       [](const nlohmann::json& e) { return e.value("position", -1) == 1 && e.contains("leg"); }));
  nlohmann::json req = {{"cmd", "fault"}};
  req.update(fault);
  REQUIRE(rig::test::control(d.sim_control(), req)["ok"]);
}

void run_fault(const Fault& f) {
  const std::string db = temp_db();
  auto d = run_demo(db);
  nlohmann::json fault = {{"device", f.device}, {"kind", f.kind}};
  if (f.extra.is_object()) fault.update(f.extra);
  inject_mid_point2(d, fault);
  REQUIRE(d.wait_event(
      "point", [](const nlohmann::json& e) { return e.value("point", -1) == 1; }, 60));
  if (!f.recover.empty()) {
    REQUIRE(rig::test::control(d.sim_control(), {{"cmd", "fault"}, {"device", f.device}, {"kind", f.recover}})["ok"]);
  }
  const int code = d.wait();
  INFO(d.text());
  CHECK(code == 1);  // a point failed or was graded fail; the others ran
  CHECK_THAT(d.text(), Catch::Contains("point 4/4"));
  auto conn = rig::storage::Db::open(db, true);
  REQUIRE(conn);
  std::map<int, std::pair<std::string, std::string>> points;  // idx → (status, reason or outcome)
  rig::test::query(**conn, "SELECT idx, status, COALESCE(reason, ''), COALESCE(outcome, '') FROM points",
                   [&](const auto& r) {
                     points[std::stoi(*r[0])] = {*r[1], *r[1] == "failed" ? *r[2] : *r[3]};
                   });
  REQUIRE(points.size() == 4);                                              // nothing lost: every point committed
  CHECK(points[0] == std::pair<std::string, std::string>{"done", "pass"});  // before the fault
  if (f.expect == "verdict:fail") {
    CHECK(points[1] == std::pair<std::string, std::string>{"done", "fail"});
  } else {
    CHECK(points[1].first == "failed");
    CHECK_THAT(points[1].second, Catch::Contains(f.expect));
  }
  int after = 0;  // the points after it, once the device recovered
  for (int idx : {2, 3}) after += points[idx].first == "done" ? 1 : 0;
  CHECK(after == 2);
  int fault_events = 0;
  rig::test::query(**conn, "SELECT COUNT(*) FROM events WHERE kind = 'fault'",
                   [&](const auto& r) { fault_events = std::stoi(*r[0]); });
  if (f.expect != "verdict:fail") CHECK(fault_events >= 1);  // a data-quality failure is no device fault
}

TEST_CASE("a kit that vanishes mid-point fails that point with the reason") {
  run_fault({"evalkit", "drop", nlohmann::json::object(), "reconnect", "evalkit"});
}

TEST_CASE("a kit that stalls mid-point fails that point") {
  run_fault({"evalkit", "stall", nlohmann::json::object(), "unstall", "evalkit"});
}

TEST_CASE("a kit that sends garbage mid-point fails that point (raw data incomplete)") {
  run_fault({"evalkit", "garbage", nlohmann::json::object(), "", "evalkit: 1 corrupt records"});
}

TEST_CASE("a receiver that hears no echo: the point is recorded and graded fail on its rejection rate") {
  run_fault({"evalkit", "no-echo", nlohmann::json{{"sensor", 1}}, "clear", "verdict:fail"});
}

TEST_CASE("a saturating receiver: the point is recorded and graded fail on its rejection rate") {
  run_fault({"evalkit", "saturate", nlohmann::json{{"sensor", 0}}, "clear", "verdict:fail"});
}

TEST_CASE("a stand that stops answering mid-point fails that point") {
  run_fault({"stand", "stall", nlohmann::json::object(), "unstall", "stand: no reply"});
}

TEST_CASE("a stand that vanishes mid-point fails that point, rigd reconnects and re-homes") {
  run_fault({"stand", "drop", nlohmann::json::object(), "reconnect", "stand"});
}

TEST_CASE("garbled lines from the stand mid-point fail that point") {
  run_fault({"stand", "garbage", nlohmann::json::object(), "", "stand: 1 garbled lines"});
}

TEST_CASE("mocap that goes silent fails the point (no ground truth), the sweep goes on when it returns") {
  run_fault({"natnet", "silent", nlohmann::json::object(), "resume", "mocap"});
}

TEST_CASE("a Crazyflie link lost for 0.8 s mid-point fails that point, telemetry resumes") {
  run_fault({"crazyflie", "link-loss", nlohmann::json{{"ms", 800}}, "", "crazyflie: link lost"});
}

TEST_CASE("a Crazyflie link lost for longer than its watchdog locks the drone: later points fail saying so") {
  const std::string db = temp_db();
  auto d = run_demo(db);
  inject_mid_point2(d, {{"device", "crazyflie"}, {"kind", "link-loss"}, {"ms", 3000}});
  CHECK(d.wait() == 1);
  auto conn = rig::storage::Db::open(db, true);
  std::vector<std::string> reasons;
  rig::test::query(**conn, "SELECT COALESCE(reason, '') FROM points WHERE status = 'failed' ORDER BY id",
                   [&](const auto& r) { reasons.push_back(*r[0]); });
  REQUIRE(reasons.size() == 3);  // the point it hit and the two after it
  CHECK_THAT(reasons[0], Catch::Contains("link lost"));
  CHECK_THAT(reasons[2], Catch::Contains("locked by its supervisor"));
}

TEST_CASE("a hard-limit alarm mid-point with on_fault pause: rigd waits for resume, then recovers the stand") {
  const std::string db = temp_db();
  auto d = run_demo(db, demo_variant(db, "pause.json", [](nlohmann::json& sw) { sw["on_fault"] = "pause"; }));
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
  rig::test::query(**conn, "SELECT status, reason FROM points ORDER BY id", [&](const auto& r) {
    if (*r[0] == "failed") reason = r[1].value_or("");
    if (*r[0] == "done") ++done;
  });
  CHECK_THAT(reason, Catch::Contains("ALARM:1") || Catch::Contains("limit"));
  CHECK(done == 3);
  int paused = 0;
  rig::test::query(**conn, "SELECT COUNT(*) FROM events WHERE detail_json LIKE '%\"paused\"%'",
                   [&](const auto& r) { paused = std::stoi(*r[0]); });
  CHECK(paused == 1);
}

TEST_CASE("a stand that reboots on a lost EEPROM mid-run: later points are refused, naming the settings") {
  const std::string db = temp_db();
  auto d = run_demo(db);
  inject_mid_point2(d, {{"device", "stand"}, {"kind", "reboot"}, {"eeprom_lost", true}});
  const int code = d.wait();
  INFO(d.text());
  CHECK(code == 1);
  auto conn = rig::storage::Db::open(db, true);
  REQUIRE(conn);
  std::map<int, std::pair<std::string, std::string>> points;
  rig::test::query(**conn, "SELECT idx, status, COALESCE(reason, '') FROM points", [&](const auto& r) {
    points[std::stoi(*r[0])] = {*r[1], *r[2]};
  });
  REQUIRE(points.size() == 4);  // nothing lost: every point committed
  CHECK(points[0].first == "done");
  CHECK(points[1].first == "failed");  // the reboot's error:7 or its banner ended it
  // Nothing moves until a technician sets them (or the bench writes them). The last point (#2,
  // run after #3) comes after a reset and the settings check.
  CHECK(points[3].first == "failed");
  CHECK(points[2].first == "failed");
  CHECK_THAT(points[2].second, Catch::Contains("settings differ from the bench") &&
                                   Catch::Contains("$110=500.000 (X max rate (mm/min); wanted 90000.000)") &&
                                   Catch::Contains("error:7 (EEPROM read failed"));
}

TEST_CASE("a hard-limit alarm while the motors settle stops them at once and not at the next move") {
  // One point that settles for 20 s with the motors on: no stand request is in flight then.
  constexpr double kSettleS = 20;
  const std::string db = temp_db();
  auto d =
      run_demo(db, demo_variant(db, "settle.json", [&](nlohmann::json& sw) {
                 sw["axes"] = {{"surface", {"table"}}, {"height_m", {0.56}}, {"speed_mps", {0.6}}, {"thrust", {0.6}}};
                 sw["profile"]["settle_s"] = kSettleS;
               }));
  REQUIRE(d.read_until("point 1/1"));
  const std::string sim_ctl = d.sim_control();
  auto truth = [&] { return rig::test::control(sim_ctl, {{"cmd", "truth"}}); };
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until && truth()["thrust"].get<double>() < 0.5) {  // control round trips
  }
  REQUIRE(truth()["thrust"].get<double>() > 0.5);
  const auto fault = rig::test::control(sim_ctl, {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit"}});
  REQUIRE(fault["ok"]);
  until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (std::chrono::steady_clock::now() < until && truth()["thrust"].get<double>() > 0) {
  }
  const auto t = truth();
  REQUIRE(t["thrust"].get<double>() == 0.0);
  // Stopped by the alarm itself, long before the settle would have ended and the next move found
  // it (sim time; before the fix the motors ran on for the rest of the settle).
  const double after_s = t["motors_stopped_t"].get<double>() - fault["t"].get<double>();
  WARN("motors stopped " << after_s * 1e3 << " ms after the limit alarm");
  CHECK(after_s >= 0);
  CHECK(after_s < kSettleS / 2);
  REQUIRE(d.read_until("motors stopped"));
  CHECK_THAT(d.text(), Catch::Contains("ALARM:1"));
}
