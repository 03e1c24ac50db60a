// Scenario files and whole recordings: validation errors name the file and field, recordings are
// deterministic per seed, and the diffuse floor decorrelates with speed as docs/physics.md §1.6 says.
#include <catch2/catch.hpp>

#include <sstream>

#include "rig/analysis/pipeline.hpp"
#include "sim/acoustics/scenario.hpp"

using namespace rig;

namespace {
const std::string kFix = std::string(RIG_SOURCE_DIR) + "/fixtures";

sim::Scenario scenario(nlohmann::json j) {
  return sim::scenario_from_json(j, "test.json", kFix + "/scenarios", kFix + "/surfaces");
}

nlohmann::json base(const std::string& surface = "table") {
  return {{"name", "t"},       {"surface", surface},   {"height_m", 0.5},
          {"duration_s", 2.0}, {"static_lead_s", 0.5}, {"profile", {{"type", "constant"}, {"speed_mps", 0.5}}}};
}
}  // namespace

TEST_CASE("every shipped surface and scenario loads") {
  for (const char* s : {"table", "carpet", "tile", "foam"}) {
    INFO(s);
    CHECK(sim::load_surface(kFix + "/surfaces/" + s + ".json").name == s);
  }
  for (const char* s : {"paper_table", "paper_carpet", "demo_table"}) {
    INFO(s);
    CHECK_NOTHROW(sim::load_scenario(kFix + "/scenarios/" + s + ".json"));
  }
}

TEST_CASE("scenario errors name the file and the field") {
  auto j = base();
  j["height_m"] = -1;
  CHECK_THROWS_WITH(scenario(j), Catch::Contains("test.json: field 'height_m'"));
  j = base();
  j["pulses"] = {{"odr_div", 3}};
  CHECK_THROWS_WITH(scenario(j), Catch::Contains("'pulses.odr_div' must be 2, 4 or 8"));
  j = base();
  j["profile"]["speeed"] = 1;
  CHECK_THROWS_WITH(scenario(j), Catch::Contains("'profile.speeed' is not a known field"));
  j = base("velvet");
  CHECK_THROWS_WITH(scenario(j), Catch::Contains("'velvet': no surface file"));
  j = base();
  j["pulses"] = {{"interval_ms", 1.0}};
  CHECK_THROWS_WITH(scenario(j), Catch::Contains("shorter than the record window"));
}

TEST_CASE("recordings are byte-identical for a seed and differ across seeds") {
  auto gen = [](uint64_t seed) {
    auto j = base("carpet");
    j["seed"] = seed;
    std::ostringstream log, truth, imu;
    sim::generate_recording(scenario(j), {&log, &truth, &imu});
    return log.str() + truth.str() + imu.str();
  };
  const std::string a = gen(3);
  CHECK(a == gen(3));
  CHECK(a != gen(4));
}

TEST_CASE("diffuse floors decorrelate with speed while the table stays coherent") {
  auto coherence = [](const std::string& surface, double v) {
    auto j = base(surface);
    j["profile"]["speed_mps"] = v;
    j["motors"] = {{"thrust", 0.0}};
    std::ostringstream log;
    sim::generate_recording(scenario(j), {&log, nullptr, nullptr});
    std::istringstream in(log.str());
    analysis::PipelineOptions po;
    po.estimator.calib_static_s = 0;
    po.estimator.min_coherence = 0;
    po.estimator.max_speed_mps = 100;
    const auto r = analysis::estimate_log(in, po);
    double s = 0;
    for (const auto& e : r.estimates) s += e.coherence;
    return s / static_cast<double>(r.estimates.size());
  };
  const double table_fast = coherence("table", 1.0);
  const double carpet_fast = coherence("carpet", 1.0);
  // Foam is fully diffuse (σ_h = 1 mm): its speckle decorrelates over millimetres of travel.
  const double foam_slow = coherence("foam", 0.05), foam_fast = coherence("foam", 1.0);
  INFO("table " << table_fast << " carpet " << carpet_fast << " foam slow " << foam_slow << " fast " << foam_fast);
  CHECK(table_fast > 0.999);
  CHECK(carpet_fast < table_fast - 0.005);
  CHECK(foam_slow > 0.95);
  CHECK(foam_fast < 0.85);
}
