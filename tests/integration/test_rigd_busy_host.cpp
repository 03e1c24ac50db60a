// A busy host and a late simulator, end to end: a 0.5 s stall of rigd's I/O thread mid-point is
// measured and stored but fails nothing the buffers held; kit records that leave late (a
// simulator behind real time) make the point invalid with that reason, not graded; records lost
// inside the kit fail the point with their number.
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "db_rows.hpp"
#include "rig/storage/store.hpp"
#include "rigd_process.hpp"
#include "sim_process.hpp"

namespace {

using rig::test::Rigd;
using rig::test::temp_db;

// One table point, whose kit data rate (about 46 kB/s: 40-sample binary records) leaves the
// simulated link's buffers room for 0.5 s without a reader (docs/architecture.md §1.7).
std::string one_point_sweep() {
  const std::string path = temp_db() + ".sweep.json";
  std::ofstream(path) << nlohmann::json{
      {"name", "busy-host"},
      {"axes", {{"surface", {"table"}}, {"height_m", {0.56}}, {"speed_mps", {0.6}}, {"thrust", {0.6}}, {"repeat", 2}}},
      {"profile", {{"x_from_mm", -600}, {"x_to_mm", -200}, {"legs", 2}, {"settle_s", 0.5}, {"static_s", 1.0}}},
      {"pulses", {{"odr_div", 2}, {"count", 40}, {"mode", "binary"}, {"schedule", "interleaved"}}},
      {"limits", {{"batrig", {{"mse", {{"pass", 0.01}, {"marginal", 0.05}}}}}}},
      {"on_fault", "skip"}}.dump();
  return path;
}

// Waits until point `position` is recording its first leg.
void wait_mid_point(const Rigd& d, int position) {
  REQUIRE(d.wait_event("progress", [position](const nlohmann::json& e) {
    return e.value("position", -1) == position && e.value("leg", 0) == 1;
  }));
}

std::map<int, std::vector<std::string>> stored_points(const std::string& db) {
  auto conn = rig::storage::Db::open(db, true);
  REQUIRE(conn);
  std::map<int, std::vector<std::string>> points;  // idx → status, reason, outcome, host timing
  rig::test::query(**conn,
                   "SELECT idx, status, COALESCE(reason, ''), COALESCE(outcome, ''), COALESCE(host_timing_json, '{}') "
                   "FROM points",
                   [&](const auto& r) {
                     points[std::stoi(*r[0])] = {*r[1], *r[2], *r[3], *r[4]};
                   });
  return points;
}

}  // namespace

TEST_CASE("a 0.5 s stall of rigd's I/O thread mid-point: the point passes, the stall is recorded") {
  const std::string db = temp_db();
  Rigd d({"--run", one_point_sweep(), "--db", db, "--debug-hooks"});
  wait_mid_point(d, 0);
  const auto stall = d.api("POST", "/api/v1/debug/stall", {{"seconds", 0.5}});
  REQUIRE(stall.status == 200);
  const int code = d.wait();
  INFO(d.text());
  CHECK(code == 0);
  const auto points = stored_points(db);
  REQUIRE(points.size() == 2);
  CHECK(points.at(0)[0] == "done");
  CHECK(points.at(0)[2] == "pass");
  const auto host = nlohmann::json::parse(points.at(0)[3]);
  CHECK(host["io_stall_max_ms"].get<double>() >= 450);     // measured: the loop was late by the stall
  CHECK(host["kit_arrival_gap_ms"].get<double>() >= 450);  // and nothing arrived meanwhile
  CHECK(nlohmann::json::parse(points.at(1)[3])["io_stall_max_ms"].get<double>() < 450);
}

TEST_CASE("the debug stall route exists only with --debug-hooks") {
  Rigd d({});
  CHECK(d.api("POST", "/api/v1/debug/stall", {{"seconds", 0.1}}).status == 404);
}

TEST_CASE("kit records sent 0.3 s late (a simulator behind real time): the point is invalid, not graded") {
  const std::string db = temp_db();
  Rigd d({"--run", one_point_sweep(), "--db", db});
  wait_mid_point(d, 0);
  nlohmann::json lag = {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "lag"}, {"ms", 300}};
  REQUIRE(rig::test::control(d.sim_control(), lag)["ok"]);
  REQUIRE(d.wait_event("point", [](const nlohmann::json& e) { return e.value("point", -1) == 0; }));
  lag["ms"] = 0;
  REQUIRE(rig::test::control(d.sim_control(), lag)["ok"]);
  const int code = d.wait();
  INFO(d.text());
  CHECK(code == 1);  // not every point was graded
  CHECK_THAT(d.text(), Catch::Contains("point invalid (not graded): simulator fell behind"));
  const auto points = stored_points(db);
  REQUIRE(points.size() == 2);
  CHECK(points.at(0)[0] == "invalid");
  CHECK_THAT(points.at(0)[1], Catch::Contains("simulator fell behind") && Catch::Contains("more than 200 ms late"));
  CHECK(points.at(0)[2].empty());  // no verdict
  CHECK(nlohmann::json::parse(points.at(0)[3])["sim_behind"].get<int>() > 0);
  CHECK(points.at(1)[0] == "done");  // the simulator caught up: the next point is graded
  CHECK(points.at(1)[2] == "pass");
}

TEST_CASE("kit records lost inside the kit fail the point with their number") {
  const std::string db = temp_db();
  Rigd d({"--run", one_point_sweep(), "--db", db});
  wait_mid_point(d, 0);
  REQUIRE(rig::test::control(d.sim_control(),
                             {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "drop-records"}, {"count", 5}})["ok"]);
  const int code = d.wait();
  INFO(d.text());
  CHECK(code == 1);
  const auto points = stored_points(db);
  REQUIRE(points.size() == 2);
  CHECK(points.at(0)[0] == "failed");
  CHECK_THAT(points.at(0)[1], Catch::Contains("evalkit: 5 records lost"));
  CHECK(points.at(1)[0] == "done");
}
