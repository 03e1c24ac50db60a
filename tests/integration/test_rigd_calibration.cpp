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
}
