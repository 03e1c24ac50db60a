// Calibration through rigd on the simulated bench: the calibration sweep's run yields a record that
// becomes active, the next run applies it (its provenance names the record and its hash, each
// point stores the offsets it was given), and a technician's activation is logged; rigctl shows
// and compares records. Synchronised on rigd's events.
#include <catch2/catch.hpp>
#include <cmath>

#include "rigd_process.hpp"

namespace {

using rig::test::Rigd;

int64_t run_to_end(const Rigd& r, const std::string& file) {
  const auto sub = r.api("POST", "/api/v1/runs", {{"file", file}, {"operator", "sim"}});
  REQUIRE(sub.status == 201);
  const int64_t run = sub.body["run"];
  REQUIRE(r.wait_event(
      "state",
      [run](const nlohmann::json& d) {
        return d.value("event", "") == "finished" && d.value("run", int64_t{0}) == run;
      },
      240));
  return run;
}

}  // namespace

TEST_CASE("a calibration sweep yields the active record and the next run applies it") {
  Rigd r({"--db", rig::test::temp_db()});
  CHECK(r.api("GET", "/api/v1/status").body["calibration"].is_null());
  const int64_t cal_run = run_to_end(r, "calibration.json");
  nlohmann::json created;
  REQUIRE(r.wait_event("calibration", [&](const nlohmann::json& d) {
    created = d;
    return d.value("event", "") == "created" || d.value("event", "") == "failed";
  }));
  INFO(created.dump());
  REQUIRE(created["event"] == "created");
  CHECK(created["run"] == cal_run);
  const int64_t id = created["id"];
  const auto rec = r.api("GET", "/api/v1/calibrations/" + std::to_string(id));
  REQUIRE(rec.status == 200);
  CHECK(rec.body["active"] == true);
  CHECK(rec.body["hash"] == created["hash"]);
  const auto& v = rec.body["values"];
  CHECK(v["phi0"].size() == 4);  // two heights, motors off and on
  CHECK(std::abs(v["velocity_scale"]["value"].get<double>() - 1) < 0.05);
  CHECK(v["velocity_scale"]["uncertainty"].get<double>() > 0);
  CHECK(v["phase_sign"]["value"] == 1.0);
  // Motive's latency as the simulator's NatNet server stamps it (fixtures/sim.json: 4 ms).
  CHECK(v["natnet_latency_s"]["value"].get<double>() == Approx(0.004).margin(0.0005));
  CHECK(v["natnet_latency_s"]["n"].get<int>() >= 4);
  CHECK(r.api("GET", "/api/v1/status").body["calibration"]["id"] == id);

  const int64_t run = run_to_end(r, "demo.json");
  const auto got = r.api("GET", "/api/v1/runs/" + std::to_string(run));
  REQUIRE(got.status == 200);
  CHECK(got.body["calibration_id"] == id);
  CHECK(got.body["provenance"]["calibration"]["hash"] == created["hash"]);
  CHECK(got.body["provenance"]["calibration"]["applies"]["flow"].empty());
  std::size_t matched = 0;
  for (const auto& p : got.body["points"]) {
    INFO(p.dump());
    CHECK(p["calibration"]["source"] == "calibration");
    CHECK(p["calibration"]["applied"]["id"] == id);
    // The demo's heights are the calibration's: the applied offset is the record's, motors on.
    const double h = p["params"]["height_m"];
    for (const auto& e : v["phi0"]) {
      if (e["motors"] != "on" || std::abs(e["height_m"].get<double>() - h) > 1e-6) continue;
      CHECK(p["calibration"]["phi0_batrig_rad"].get<double>() == Approx(e["batrig_rad"]["value"].get<double>()));
      ++matched;
    }
  }
  CHECK(matched == got.body["points"].size());  // every point's height was calibrated
  // The calibration run itself applied none: its points measured their own offsets.
  const auto own = r.api("GET", "/api/v1/runs/" + std::to_string(cal_run));
  CHECK(own.body["calibration_id"].is_null());
  CHECK(own.body["points"][0]["calibration"]["source"] == "static_lead");

  auto [code, out] = r.rigctl("calibrations");
  CHECK(code == 0);
  CHECK_THAT(out, Catch::Contains("yes") && Catch::Contains(created["hash"].get<std::string>().substr(0, 12)));
  auto [ccode, cmp] = r.rigctl("calibration compare " + std::to_string(id) + " --with " + std::to_string(id));
  CHECK(ccode == 0);
  CHECK_THAT(cmp, Catch::Contains("velocity_scale"));
  const auto again = r.api("POST", "/api/v1/calibrations/" + std::to_string(id) + "/activate",
                           {{"who", "ana"}, {"why", "checked by hand"}});
  CHECK(again.status == 200);
  CHECK(again.body["activated_by"] == "ana");
  const auto list = r.api("GET", "/api/v1/calibrations");
  REQUIRE(list.body["log"].size() == 2);
  CHECK(list.body["log"][0]["why"] == "checked by hand");
  CHECK(r.api("POST", "/api/v1/calibrations/999/activate", nlohmann::json::object()).status == 404);
  CHECK(r.api("POST", "/api/v1/calibrations/1/activate", nlohmann::json::object(), false).status == 401);
  CHECK(r.api("GET", "/api/v1/calibrations/x").status == 400);

  // Rescoring: with the calibration the run applied, the rebuilt recording gives the original
  // analysis figure for figure (the stored rows are the whole input); without one, each point's
  // static lead again. Both are new versions; version 1 stays the run's own.
  const std::string runs = "/api/v1/runs/" + std::to_string(run);
  const auto same = r.api("POST", runs + "/rescore", {{"calibration", id}, {"who", "ana"}});
  REQUIRE(same.status == 201);
  CHECK(same.body["version"] == 2);
  CHECK(same.body["skipped"].empty());
  const auto v1 = r.api("GET", runs + "/analyses/1"), v2 = r.api("GET", runs + "/analyses/2");
  REQUIRE(v1.status == 200);
  REQUIRE(v2.status == 200);
  REQUIRE(v2.body["points"].size() == v1.body["points"].size());
  for (std::size_t i = 0; i < v1.body["points"].size(); ++i) {
    const auto &a = v1.body["points"][i], &b = v2.body["points"][i];
    INFO(a.dump() << "\n" << b.dump());
    CHECK(a["outcome"] == b["outcome"]);
    CHECK(a["calibration"] == b["calibration"]);
    for (const auto& [m, x] : a["metrics"].items()) {
      CHECK(b["metrics"][m]["n"] == x["n"]);
      if (x["mse"].is_number())
        CHECK(b["metrics"][m]["mse"].get<double>() == Approx(x["mse"].get<double>()).epsilon(1e-12));
    }
  }
  nlohmann::json event;
  CHECK(r.wait_event("analysis", [&](const nlohmann::json& d) {
    event = d;
    return d.value("version", 0) == 2;
  }));
  CHECK(event["calibration_id"] == id);
  auto [rcode, rout] = r.rigctl("rescore " + std::to_string(run) + " --calibration none");
  CHECK(rcode == 0);
  CHECK_THAT(rout, Catch::Contains("analysis version 3") && Catch::Contains("batrig"));
  const auto v3 = r.api("GET", runs + "/analyses/3");
  REQUIRE(v3.status == 200);
  CHECK(v3.body["calibration_id"].is_null());
  bool moved = false;
  for (std::size_t i = 0; i < v3.body["points"].size(); ++i) {
    CHECK(v3.body["points"][i]["calibration"]["source"] == "static_lead");
    moved |= v3.body["points"][i]["metrics"]["batrig"]["mse"] != v1.body["points"][i]["metrics"]["batrig"]["mse"];
  }
  CHECK(moved);  // another zero-velocity offset: other figures
  const auto versions = r.api("GET", runs + "/analyses");
  REQUIRE(versions.body.size() == 3);
  CHECK(versions.body[0]["original"] == true);
  CHECK(versions.body[0]["calibration_id"] == id);
  CHECK(versions.body[2]["created_by"] != "");
  CHECK(r.api("GET", runs).body["calibration_id"] == id);  // the run's own provenance is untouched
  CHECK(r.api("POST", runs + "/rescore", nlohmann::json::object()).status == 400);
  CHECK(r.api("POST", runs + "/rescore", {{"calibration", 999}}).status == 404);
  CHECK(r.api("POST", "/api/v1/runs/999/rescore", {{"calibration", nullptr}}).status == 404);
  CHECK(r.api("GET", runs + "/analyses/9").status == 404);
  // A calibration sweep measures its own offsets: rescored with none only.
  const std::string cal_runs = "/api/v1/runs/" + std::to_string(cal_run);
  const auto own_cal = r.api("POST", cal_runs + "/rescore", {{"calibration", id}});
  CHECK(own_cal.status == 409);
  CHECK_THAT(own_cal.raw, Catch::Contains("calibration sweep"));
  CHECK(r.api("POST", cal_runs + "/rescore", {{"calibration", nullptr}}).status == 201);
  auto [bcode, bout] = r.rigctl("rescore " + std::to_string(run));
  CHECK(bcode == 2);
  CHECK_THAT(bout, Catch::Contains("--calibration"));
}
