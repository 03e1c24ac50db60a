// Rig health from numeric drift, end to end on the simulated bench: a calibrated rig's nightly job
// establishes its baseline, the simulator's drifting receiver (a phase response moving away from
// the calibration) makes the next night degraded and the one after quarantined with the metrics
// that moved; the quarantined rig refuses the nightly job but runs a calibration sweep, whose new
// record absorbs the drift; a technician clears the rig (recorded) and the next night is good.
// Each step synchronises on rigd's "health" and "job" events.
#include <catch2/catch.hpp>

#include "rigd_process.hpp"
#include "sim_process.hpp"

namespace {

using nlohmann::json;
using rig::test::Rigd;

json job(const std::string& name, const std::string& sweep, const json& baseline) {
  json j = {{"name", name}, {"sweep", sweep}, {"when", "0 2 * * *"}, {"time_zone", "UTC"}};
  if (!baseline.is_null()) j["baseline"] = baseline;
  return j;
}

// Runs job `name` now and returns its health event for that run (a run after `after`: the event
// stream replays earlier nights first).
json night(const Rigd& r, const std::string& name, int64_t after) {
  REQUIRE(r.api("POST", "/api/v1/jobs/" + name + "/run", json::object()).status == 200);
  int64_t run = 0;
  REQUIRE(r.wait_event(
      "job",
      [&](const json& d) {
        if (d.value("job", "") != name || d.value("kind", "") != "finished") return false;
        run = d["run"];
        return run > after;
      },
      400));
  json h;
  REQUIRE(r.wait_event("health", [&](const json& d) {
    h = d;
    return d.contains("run") && d["run"].is_number() && d["run"] == run;  // a clearing names no run
  }));
  return h;
}

// Whether a metric whose description starts with `what` moved ("abs_bias batrig": batrig or
// batrig_raw, the same phase pairs before and after the filter).
bool moved(const json& h, const std::string& what) {
  for (const auto& m : h["moved"])
    if (m.get<std::string>().rfind(what, 0) == 0) return true;
  return false;
}

void drift(const Rigd& r, double rad) {
  const json reply = rig::test::control(
      r.sim_control(), {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "drift"}, {"sensor", 1}, {"rad", rad}});
  REQUIRE(reply["ok"] == true);
}

int64_t calibration_created(const Rigd& r, int64_t after) {
  int64_t id = 0;
  REQUIRE(r.wait_event(
      "calibration",
      [&](const json& d) {
        if (d.value("event", "") != "created" || d.value("id", int64_t{0}) <= after) return false;
        id = d["id"];
        return true;
      },
      400));
  return id;
}

}  // namespace

TEST_CASE("a drifting receiver takes the rig from good to degraded to quarantined and a calibration brings it back") {
  Rigd r({"--db", rig::test::temp_db(), "--debug-hooks"});
  // The job clock at noon: no 02:00 due time can fire by itself while the test runs.
  REQUIRE(r.api("POST", "/api/v1/debug/clock", {{"now", "2027-06-15T12:00:00Z"}}).status == 200);
  REQUIRE(r.api("POST", "/api/v1/jobs", job("recal", "calibration.json", nullptr)).status == 201);
  REQUIRE(r.api("POST", "/api/v1/jobs", job("nightly", "demo.json", {{"first", true}})).status == 201);
  REQUIRE(r.api("POST", "/api/v1/jobs/recal/run", json::object()).status == 200);
  const int64_t first_cal = calibration_created(r, 0);

  const json base = night(r, "nightly", 0);
  CHECK(base["event"] == "baseline");
  CHECK(base["state"] == "good");

  drift(r, 0.03);  // ≈ 0.04 m/s of bias through the calibration's fixed offset: ×4 the floor of 0.01
  const json degraded = night(r, "nightly", base["run"]);
  INFO(degraded.dump());
  CHECK(degraded["state"] == "degraded");
  CHECK(degraded["baseline_run"] == base["run"]);
  CHECK(moved(degraded, "abs_bias batrig"));
  CHECK(r.api("GET", "/api/v1/status").body["rig_health"]["state"] == "degraded");

  drift(r, 0.08);
  const json quarantined = night(r, "nightly", degraded["run"]);
  INFO(quarantined.dump());
  CHECK(quarantined["state"] == "quarantined");
  CHECK(moved(quarantined, "abs_bias batrig"));

  // The full judgement is stored: every metric with its ratio and interval.
  const auto hist = r.api("GET", "/api/v1/health/history?limit=1");
  REQUIRE(hist.status == 200);
  const auto& last = hist.body["history"][0];
  bool found = false;
  for (const auto& m : last["detail"]["metrics"]) {
    if (m["metric"] != "abs_bias" || m["subject"] != "batrig") continue;
    found = true;
    CHECK(m["lo"].get<double>() > 2);
    CHECK(m["value"].get<double>() > m["degrade_limit"].get<double>());
  }
  CHECK(found);

  // Quarantined: the nightly job is refused (recorded), a calibration sweep still runs.
  REQUIRE(r.api("POST", "/api/v1/jobs/nightly/run", json::object()).status == 200);
  json refused;
  REQUIRE(r.wait_event("job", [&](const json& d) {
    refused = d;
    return d.value("job", "") == "nightly" && d.value("kind", "") == "refused";
  }));
  CHECK_THAT(refused["detail"]["why"].get<std::string>(), Catch::Contains("quarantined"));
  auto [hcode, hout] = r.rigctl("health");
  CHECK(hcode == 1);
  CHECK_THAT(hout, Catch::Contains("quarantined"));
  REQUIRE(r.api("POST", "/api/v1/jobs/recal/run", json::object()).status == 200);
  const int64_t second_cal = calibration_created(r, first_cal);
  CHECK(second_cal > first_cal);

  // A technician clears the rig; the next night, with the new calibration, is good again.
  CHECK(r.api("POST", "/api/v1/health/clear", json::object()).status == 400);  // why is required
  auto [ccode, cout] = r.rigctl("health clear --why 'recalibrated after the drift'");
  CHECK(ccode == 0);
  const auto cleared = r.api("GET", "/api/v1/health");
  CHECK(cleared.body["state"] == "good");
  CHECK(r.api("POST", "/api/v1/health/clear", {{"why", "again"}}).status == 409);  // nothing to clear
  const json good = night(r, "nightly", quarantined["run"]);
  INFO(good.dump());
  CHECK(good["state"] == "good");
  CHECK(good["level"] == "ok");
  // The trend the page plots: batrig's |bias| over the judged nights rises with the drift and
  // falls back after the calibration.
  std::vector<double> trend;
  const auto all = r.api("GET", "/api/v1/health/history");
  for (const auto& h : all.body["history"]) {
    if (h["event"] != "judged") continue;
    for (const auto& m : h["detail"]["metrics"])
      if (m["metric"] == "abs_bias" && m["subject"] == "batrig") trend.insert(trend.begin(), m["value"].get<double>());
  }
  REQUIRE(trend.size() == 3);  // degraded, quarantined, good
  CHECK(trend[1] > trend[0]);
  CHECK(trend[2] < trend[0] / 2);
  auto [lcode, lout] = r.rigctl("health history");
  CHECK(lcode == 0);
  CHECK_THAT(lout, Catch::Contains("cleared") && Catch::Contains("recalibrated after the drift") &&
                       Catch::Contains("quarantined") && Catch::Contains("baseline"));
}
