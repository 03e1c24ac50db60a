// Calibration records from stored rows: the zero-velocity offsets per height and motors (circular
// means of the points' static leads, with their standard errors), the velocity scale, phase sign
// and effective baseline from the moving points' slopes against mocap, the kit's clock drift; the
// values a later point applies (interpolated in height, on the circle); the content hash; the
// comparison of two records; storage with activation and roll-back.
#include <stdlib.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <random>

#include "rig/calibration/record.hpp"
#include "rig/calibration/store.hpp"
#include "rig/storage/statement.hpp"

namespace {

using nlohmann::json;
using rig::storage::Db;
using rig::storage::Statement;
namespace cal = rig::calibration;
constexpr double kPi = 3.14159265358979323846;

struct Store {
  std::string dir, path;
  std::unique_ptr<Db> db;
  Store() {
    char t[] = "/tmp/rig-cal-XXXXXX";
    REQUIRE(::mkdtemp(t));
    dir = t;
    path = dir + "/c.sqlite";
    auto w = rig::storage::Writer::open(path);  // creates and migrates the schema
    REQUIRE(w);
    w.value().reset();
    auto d = Db::open(path, false);
    REQUIRE(d);
    db = std::move(d.value());
  }
  ~Store() {
    db.reset();
    std::filesystem::remove_all(dir);
  }
  int64_t run(const std::string& kind, const std::string& status, double phase_sign = 1) {
    Statement(*db,
              "INSERT INTO runs(created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, status) "
              "VALUES ('2026-12-18T10:00:00Z', 'calibration', ?, 'sim', '{}', ?, ?)")
        .bind(1, json{{"kind", kind}}.dump())
        .bind(2, json{{"baseline_m", 0.038}, {"phase_sign", phase_sign}, {"sensor_model", "ICU-10201"}}.dump())
        .bind(3, status)
        .run();
    return db->last_insert_id();
  }
  /// A done point whose static lead measured (phi0_b, phi0_p), with estimates truth = k · v_raw.
  int64_t point(int64_t run, int idx, double h, double speed, double thrust, double phi0_b, double phi0_p, double k) {
    Statement(*db, "INSERT INTO points(run_id, idx, params_json, status, calib_json) VALUES (?, ?, ?, 'done', ?)")
        .bind(1, run)
        .bind(2, idx)
        .bind(3, json{{"height_m", h}, {"speed_mps", speed}, {"thrust", thrust}, {"surface", "table"}}.dump())
        .bind(4, json{{"phi0_batrig_rad", phi0_b}, {"phi0_paper_rad", phi0_p}, {"source", "static_lead"}}.dump())
        .run();
    const int64_t id = db->last_insert_id();
    std::mt19937 rng(static_cast<unsigned>(idx));
    std::normal_distribution<double> noise(0, 0.01);
    Statement e(
        *db,
        "INSERT INTO estimates(point_id, seq, t, v_raw, v, reject, paper_reject, v_truth) VALUES (?,?,?,?,?,?,'',?)");
    for (int i = 0; i < 100; ++i) {
      const double v = speed * std::sin(i * 0.1);
      e.bind(1, id).bind(2, i).bind(3, i * 0.02).bind(4, v).bind(5, v).bind(6, "").bind(7, k * v + noise(rng)).run();
    }
    Statement(*db, "INSERT INTO alignment(point_id, device, drift_ppm, poor) VALUES (?, 'evalkit', ?, 0)")
        .bind(1, id)
        .bind(2, -40.0 - idx)
        .run();
    return id;
  }
};

/// The calibration sweep's shape: both heights, motors off and on, two points each.
int64_t calibration_run(Store& s, double k, double phase_sign = 1) {
  const int64_t run = s.run("calibration", "finished", phase_sign);
  int idx = 0;
  for (double h : {0.40, 0.56})
    for (double thrust : {0.0, 0.6})
      for (double speed : {0.3, 0.6}) {
        const double phi_b = -0.75 + (h - 0.40) * 0.5 + (thrust > 0 ? 0.002 : 0) + 0.001 * (speed > 0.4 ? 1 : -1);
        s.point(run, idx, h, speed, thrust, phi_b, phi_b + 0.004, k * (1 + 0.002 * (idx % 2 ? 1 : -1)));
        ++idx;
      }
  Statement(*s.db, "INSERT INTO run_sensors(run_id, sensor_id, fop_hz) VALUES (?, 0, 175100), (?, 1, 174900)")
      .bind(1, run)
      .bind(2, run)
      .run();
  return run;
}

}  // namespace

TEST_CASE("a calibration run yields offsets per height and motors and the scale with their uncertainties") {
  Store s;
  const int64_t run = calibration_run(s, 1.02);
  const json r = cal::derive_record(*s.db, run);
  CHECK(r["bench"] == "sim");
  CHECK(r["source_run"] == run);
  CHECK(r["identity"]["sensors"]["0"]["fop_hz"] == 175100);
  const json& v = r["values"];
  REQUIRE(v["phi0"].size() == 4);
  const json& low_off = v["phi0"][0];
  CHECK(low_off["height_m"] == Approx(0.40));
  CHECK(low_off["motors"] == "off");
  CHECK(low_off["batrig_rad"]["value"].get<double>() == Approx(-0.75).margin(1e-9));  // the two speeds' mean
  CHECK(low_off["batrig_rad"]["uncertainty"].get<double>() == Approx(0.001).epsilon(0.01));
  CHECK(low_off["batrig_rad"]["n"] == 2);
  CHECK(low_off["paper_rad"]["value"].get<double>() == Approx(-0.746).margin(1e-9));
  CHECK(v["phi0"][3]["batrig_rad"]["value"].get<double>() == Approx(-0.75 + 0.08 + 0.002).margin(1e-9));
  CHECK(v["velocity_scale"]["value"].get<double>() == Approx(1.02).epsilon(1e-3));
  CHECK(v["velocity_scale"]["uncertainty"].get<double>() > 0);
  CHECK(v["velocity_scale"]["uncertainty"].get<double>() < 0.002);
  CHECK(v["velocity_scale"]["n"] == 8);
  CHECK(v["phase_sign"]["value"] == 1.0);
  CHECK(v["baseline_m"]["value"].get<double>() == Approx(0.038 / 1.02).epsilon(1e-3));
  CHECK(v["kit_clock_drift_ppm"]["value"].get<double>() == Approx(-43.5));
  CHECK(r["not_measured"].size() == 2);
}

TEST_CASE("a reversed sensor pair shows as a negative slope and flips the phase sign") {
  Store s;
  const json r = cal::derive_record(*s.db, calibration_run(s, -0.98, -1));
  CHECK(r["values"]["phase_sign"]["value"] == 1.0);  // the bench said -1, the data say the other way
  CHECK(r["values"]["velocity_scale"]["value"].get<double>() == Approx(0.98).epsilon(1e-3));
}

TEST_CASE("a run that is no finished calibration sweep yields no record and says why") {
  Store s;
  CHECK_THROWS_WITH(cal::derive_record(*s.db, 99), "no run 99");
  const int64_t test = s.run("test", "finished");
  CHECK_THROWS_WITH(cal::derive_record(*s.db, test), Catch::Contains("is not a calibration sweep"));
  const int64_t aborted = s.run("calibration", "aborted");
  CHECK_THROWS_WITH(cal::derive_record(*s.db, aborted), Catch::Contains("is aborted, not finished"));
  const int64_t empty = s.run("calibration", "finished");
  CHECK_THROWS_WITH(cal::derive_record(*s.db, empty), Catch::Contains("no point whose static lead"));
  const int64_t still = s.run("calibration", "finished");
  s.point(still, 0, 0.4, 0.0, 0.0, -0.7, -0.7, 1.0);  // static only: no slope
  CHECK_THROWS_WITH(cal::derive_record(*s.db, still), Catch::Contains("no moving point"));
}

TEST_CASE("a point applies offsets interpolated in height on the circle and nearest outside") {
  const json rec = {
      {"id", 7},
      {"values",
       {{"phi0",
         {{{"height_m", 0.40}, {"motors", "on"}, {"batrig_rad", {{"value", 3.0}}}, {"paper_rad", {{"value", 0.1}}}},
          {{"height_m", 0.56}, {"motors", "on"}, {"batrig_rad", {{"value", -3.0}}}, {"paper_rad", {{"value", 0.3}}}},
          {{"height_m", 0.40}, {"motors", "off"}, {"batrig_rad", {{"value", 1.0}}}, {"paper_rad", {{"value", 1.0}}}}}},
        {"phase_sign", {{"value", -1.0}}},
        {"baseline_m", {{"value", 0.0375}}}}}};
  const auto mid = cal::applied_for(rec, 0.48, true);
  CHECK(mid.id == 7);
  // 3.0 → −3.0 the short way round passes π, not 0.
  CHECK(std::abs(std::remainder(*mid.phi0_batrig_rad - kPi, 2 * kPi)) < 1e-9);
  CHECK(*mid.phi0_paper_rad == Approx(0.2));
  CHECK(*mid.phase_sign == -1.0);
  CHECK(*mid.baseline_m == 0.0375);
  CHECK(*cal::applied_for(rec, 0.30, true).phi0_batrig_rad == Approx(3.0));
  CHECK(*cal::applied_for(rec, 0.70, true).phi0_batrig_rad == Approx(-3.0));
  CHECK(*cal::applied_for(rec, 0.56, false).phi0_batrig_rad == Approx(1.0));  // motors off: its own values
  const json on_only = {{"values", {{"phi0", json::array({rec["values"]["phi0"][0]})}}}};
  CHECK(*cal::applied_for(on_only, 0.40, false).phi0_batrig_rad == Approx(3.0));  // none for off: on's
  CHECK_FALSE(cal::applied_for(on_only, 0.40, true).phase_sign);
}

TEST_CASE("the hash covers the values and nothing else") {
  Store s;
  json r = cal::derive_record(*s.db, calibration_run(s, 1.0));
  const std::string h = cal::record_hash(r);
  CHECK(h.size() == 64);
  json same = json::parse(r.dump());
  same["id"] = 12;
  same["active"] = true;
  CHECK(cal::record_hash(same) == h);
  same["values"]["velocity_scale"]["value"] = 1.0001;
  CHECK(cal::record_hash(same) != h);
}

TEST_CASE("two records compared value by value with the combined uncertainty") {
  const json a = {{"values",
                   {{"velocity_scale", {{"value", 1.00}, {"uncertainty", 0.003}}},
                    {"fop_hz", {{"0", {{"value", 175000}, {"uncertainty", 50}}}, {"1", {{"value", 174000}}}}},
                    {"phi0",
                     {{{"height_m", 0.4},
                       {"motors", "on"},
                       {"batrig_rad", {{"value", 3.1}, {"uncertainty", 0.01}}},
                       {"paper_rad", {{"value", 0.0}, {"uncertainty", nullptr}}}}}}}}};
  const json b = {{"values",
                   {{"velocity_scale", {{"value", 1.05}, {"uncertainty", 0.004}}},
                    {"fop_hz", {{"0", {{"value", 175300}, {"uncertainty", 50}}}}},
                    {"phi0",
                     {{{"height_m", 0.4},
                       {"motors", "on"},
                       {"batrig_rad", {{"value", -3.1}, {"uncertainty", 0.01}}},
                       {"paper_rad", {{"value", 0.2}, {"uncertainty", 0.01}}}}}}}}};
  const json d = cal::compare(a, b);
  CHECK(d["velocity_scale"]["delta"].get<double>() == Approx(0.05));
  CHECK(d["velocity_scale"]["sigma"].get<double>() == Approx(0.005));
  CHECK(d["velocity_scale"]["z"].get<double>() == Approx(10));
  CHECK(d["phi0 0.40 m motors on batrig_rad"]["delta"].get<double>() == Approx(2 * kPi - 6.2));
  CHECK(d["phi0 0.40 m motors on paper_rad"]["z"].is_null());  // a has no uncertainty
  CHECK(d["fop_hz.0"]["delta"].get<double>() == Approx(300));
  CHECK_FALSE(d.contains("fop_hz.1"));  // only in a
}

TEST_CASE("records are versioned per bench and activation rolls back with who and why") {
  Store s;
  const json r = cal::derive_record(*s.db, calibration_run(s, 1.0));
  const json first = cal::insert_record(*s.db, r);
  const json second = cal::insert_record(*s.db, r);
  CHECK(second["id"].get<int64_t>() > first["id"].get<int64_t>());
  CHECK(first["hash"] == second["hash"]);
  CHECK_FALSE(cal::active_record(*s.db, "sim"));
  cal::activate(*s.db, "sim", second["id"], "ana", "nightly calibration");
  CHECK(cal::active_record(*s.db, "sim")->at("id") == second["id"]);
  cal::activate(*s.db, "sim", first["id"], "ana", "roll back: the carpet was wet");
  const auto active = cal::active_record(*s.db, "sim");
  CHECK(active->at("id") == first["id"]);
  CHECK(active->at("activated_by") == "ana");
  const json list = cal::list_records(*s.db, "sim");
  REQUIRE(list["calibrations"].size() == 2);
  CHECK(list["calibrations"][0]["active"] == false);
  CHECK(list["calibrations"][1]["active"] == true);
  REQUIRE(list["log"].size() == 2);
  CHECK(list["log"][0]["why"] == "roll back: the carpet was wet");
  CHECK_THROWS_WITH(cal::activate(*s.db, "other-rig", first["id"], "ana", ""),
                    Catch::Contains("belongs to bench 'sim'"));
  CHECK_THROWS_WITH(cal::get_record(*s.db, 999), "no calibration 999");
}
