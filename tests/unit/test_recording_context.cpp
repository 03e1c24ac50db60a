// The recording context stored with every point (what a rescore needs besides the rows): it reads
// back to the same recording, and a damaged one is refused naming the field.
#include <catch2/catch.hpp>

#include "rig/analysis/recording_context.hpp"

namespace {

using rig::analysis::PointRecording;

PointRecording sample() {
  PointRecording r;
  r.height_m = 0.4;
  r.temperature_c = 23.5;
  r.humidity_pct = 41;
  r.host_static_end = 1234.000123456789;
  r.kit_ready_s = 0.0031;
  r.header.sample_rate_sps = 1250.5;
  r.header.decimation = 2;
  r.header.content = rig::protocols::RsContent::kAmp;
  r.header.dialect = rig::protocols::RsDialect::kChirp;
  rig::protocols::RsSensorInfo s;
  s.id = 1;
  s.fop_hz = 40123;
  s.nb_samples = 60;
  s.first_skipped = 4;
  s.range_cm = {1.5, 2.25, 3.0};
  r.header.sensors = {s};
  r.kit_clock = {12.5, -42.5e-6, 1e-4, 2e-3, 300, 290, false};
  r.mocap_clock = {-3.25, 1e-6, 2e-4, 3e-3, 1000, 990, false};
  r.drone_clock = {7.0, 5e-6, 3e-4, 4e-3, 20, 5, true};
  return r;
}

void same_fit(const rig::timesync::ClockFit& a, const rig::timesync::ClockFit& b) {
  CHECK(a.offset_s == b.offset_s);
  CHECK(a.drift == b.drift);
  CHECK(a.residual_rms_s == b.residual_rms_s);
  CHECK(a.residual_max_s == b.residual_max_s);
  CHECK(a.n == b.n);
  CHECK(a.used == b.used);
  CHECK(a.poor == b.poor);
}

}  // namespace

TEST_CASE("a recording context reads back to the recording it was written from") {
  const PointRecording r = sample();
  rig::sweep::KitBench kit;
  kit.sensor_a = 1;
  kit.sensor_b = 0;
  kit.baseline_m = 0.0379;
  kit.phase_sign = -1;
  // Through text, as stored: doubles survive exactly.
  const auto j = nlohmann::json::parse(rig::analysis::recording_context(r, kit).dump());
  PointRecording back;
  const rig::sweep::KitBench k = rig::analysis::recording_from_context(j, back);
  CHECK(back.height_m == r.height_m);
  CHECK(back.temperature_c == r.temperature_c);
  CHECK(back.humidity_pct == r.humidity_pct);
  CHECK(back.host_static_end == r.host_static_end);
  CHECK(back.kit_ready_s == r.kit_ready_s);
  CHECK(back.header == r.header);
  same_fit(back.kit_clock, r.kit_clock);
  same_fit(back.mocap_clock, r.mocap_clock);
  same_fit(back.drone_clock, r.drone_clock);
  CHECK(k.sensor_a == 1);
  CHECK(k.sensor_b == 0);
  CHECK(k.baseline_m == 0.0379);
  CHECK(k.phase_sign == -1);
}

TEST_CASE("a damaged recording context is refused naming the field") {
  auto j = rig::analysis::recording_context(sample(), rig::sweep::KitBench{});
  PointRecording out;
  auto refused = [&](const nlohmann::json& bad, const std::string& field) {
    try {
      rig::analysis::recording_from_context(bad, out);
      FAIL("accepted");
    } catch (const std::invalid_argument& e) {
      CHECK_THAT(e.what(), Catch::Contains(field));
    }
  };
  auto no_height = j;
  no_height.erase("height_m");
  refused(no_height, "'height_m'");
  auto bad_fit = j;
  bad_fit["clocks"]["natnet"]["drift"] = "fast";
  refused(bad_fit, "clock natnet: 'drift' has the wrong type");
  auto bad_sensor = j;
  bad_sensor["header"]["sensors"][0].erase("fop_hz");
  refused(bad_sensor, "'fop_hz'");
  refused(nlohmann::json::array(), "'height_m'");
  // Integer fields beyond their type are refused, not cast (found by fuzzing).
  auto huge = j;
  huge["header"]["decimation"] = 1.3e25;
  refused(huge, "'decimation' must be a whole number in range");
  auto negative = j;
  negative["clocks"]["evalkit"]["n"] = -1;
  refused(negative, "'n' must be a whole number in range");
  // A size_t field held as a signed integer (as nlohmann stores an int64) is in range: it was
  // compared against SIZE_MAX cast to int64 (-1) and refused.
  auto signed_n = j;
  signed_n["clocks"]["evalkit"]["n"] = int64_t{5};
  CHECK_NOTHROW(rig::analysis::recording_from_context(signed_n, out));
  CHECK(out.kit_clock.n == 5);
}
