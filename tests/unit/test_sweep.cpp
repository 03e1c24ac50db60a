// Bench and sweep files: validation errors name file and field; expansion; planning orders
// points to minimise manual changeovers, lists them, refuses what the bench cannot do, and
// estimates the duration from the trapezoidal legs.
#include <catch2/catch.hpp>

#include "protocols/json_fields.hpp"
#include "rig/sweep/sweep.hpp"

using namespace rig::sweep;

namespace {
const std::string kFix = std::string(RIG_SOURCE_DIR) + "/fixtures";
}

TEST_CASE("shipped bench and sweep files load") {
  const Bench sim = load_bench(kFix + "/bench-sim.json");
  CHECK(sim.simulated);
  CHECK(sim.stand.port.path == "sim:stand");
  const Bench real = load_bench(kFix + "/bench-example.json");
  CHECK(real.stand.port.vid == 0x2341);
  CHECK(real.stand.has_z);
  CHECK(real.scheduling.policy == rig::SchedPolicy::kFifo);
  CHECK(real.scheduling.priority == 10);
  CHECK(real.stand.grbl_settings.at(110) == 72000);  // what the controller's $$ must show
  CHECK(sim.stand.grbl_settings.at(20) == 1);
  const Sweep paper = load_sweep(kFix + "/sweeps/paper.json");
  REQUIRE(paper.points.size() == 2);
  CHECK(paper.points[1].height_m == 0.55);
  CHECK(paper.limits.at("batrig").mse->pass == 0.005);
  CHECK(load_sweep(kFix + "/sweeps/demo.json").points.size() == 4);
  CHECK(real.drone.link == "radio://0/80/2M/E7E7E7E7E7");
  CHECK(real.drone.simulated_dongle.empty());  // a real Crazyradio on USB
  const Bench radio = load_bench(kFix + "/bench-sim-radio.json");
  CHECK(radio.drone.simulated_dongle == "sim:crazyradio");
}

TEST_CASE("a bench's crazyflie link: udp or radio URIs, the simulated dongle only with radio") {
  auto bench = rig::protocols::read_json_file(kFix + "/bench-sim.json");
  bench["crazyflie"]["link"] = "radio://0/126/2M";
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"),
                    Catch::Contains("'crazyflie.link'") && Catch::Contains("channel must be 0..125, not '126'"));
  bench["crazyflie"]["link"] = "serial:///dev/ttyUSB0";
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"), Catch::Contains("must be udp://host:port, radio://"));
  bench["crazyflie"]["link"] = "udp://127.0.0.1:19850";
  bench["crazyflie"]["simulated_dongle"] = "sim:crazyradio";
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"), Catch::Contains("only goes with a radio:// link"));
  bench["crazyflie"]["link"] = "radio://0/80/2M";
  bench["crazyflie"]["simulated_dongle"] = "nowhere";
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"), Catch::Contains("must be host:port or sim:<key>"));
  bench["crazyflie"]["simulated_dongle"] = "127.0.0.1:19851";
  CHECK(bench_from_json(bench, "b.json").drone.link == "radio://0/80/2M");
}

TEST_CASE("bad bench and sweep files are refused with the file and field named") {
  auto bench = rig::protocols::read_json_file(kFix + "/bench-sim.json");
  bench["stand"]["x_max_mm"] = -900;
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"), Catch::Contains("b.json: field 'stand.x_max_mm'"));
  bench = rig::protocols::read_json_file(kFix + "/bench-sim.json");
  bench["evalkit"]["port"] = nlohmann::json{{"vid", "zz"}};
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"), Catch::Contains("'evalkit.port.vid' must be a 4-digit hex"));
  bench = rig::protocols::read_json_file(kFix + "/bench-sim.json");
  bench["scheduling"] = "realtime";
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"),
                    Catch::Contains("field 'scheduling'") && Catch::Contains("fifo, rr or off"));
  bench = rig::protocols::read_json_file(kFix + "/bench-sim.json");
  bench["stand"]["grbl_settings"]["$999"] = 1;
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"),
                    Catch::Contains("'stand.grbl_settings.$999' is not a Grbl 1.1 setting"));
  bench = rig::protocols::read_json_file(kFix + "/bench-sim.json");
  bench["stand"]["grbl_settings"]["$110"] = 60000;  // 1 m/s: below the bench's 1.5 m/s
  CHECK_THROWS_WITH(bench_from_json(bench, "b.json"),
                    Catch::Contains("'stand.max_speed_mps' exceeds the controller's $110"));
  auto sw = rig::protocols::read_json_file(kFix + "/sweeps/demo.json");
  sw["axes"]["height_m"] = {0.4, "high"};
  CHECK_THROWS_WITH(sweep_from_json(sw, "s.json"), Catch::Contains("'axes.height_m' must contain numbers only"));
  sw = rig::protocols::read_json_file(kFix + "/sweeps/demo.json");
  sw["points"] = nlohmann::json::array();
  CHECK_THROWS_WITH(sweep_from_json(sw, "s.json"), Catch::Contains("either 'axes' or 'points'"));
  sw = rig::protocols::read_json_file(kFix + "/sweeps/demo.json");
  sw["limits"]["laser"] = nlohmann::json::object();
  CHECK_THROWS_WITH(sweep_from_json(sw, "s.json"), Catch::Contains("'limits.laser' is not a method"));
  sw = rig::protocols::read_json_file(kFix + "/sweeps/demo.json");
  sw["pulses"]["first"] = 100;
  sw["pulses"]["count"] = 300;
  CHECK_THROWS_WITH(sweep_from_json(sw, "s.json"), Catch::Contains("first + count exceeds samples"));
}

TEST_CASE("range errors show numbers as a person writes them") {
  // std::to_string printed 1e308 as 309 digits and 1e-9 as 0.000000 (found by the CLI fuzz).
  const nlohmann::json j{{"a", 1e308}, {"b", 1e-9}, {"c", {0.5, -7.25}}};
  const rig::protocols::JsonReader r(j, "f.json");
  CHECK_THROWS_WITH(r.number("a", 0.01, 86400), "f.json: field 'a' = 1e+308 is outside [0.01, 86400]");
  CHECK_THROWS_WITH(r.number("b", 1e-6, 1), "f.json: field 'b' = 1e-09 is outside [1e-06, 1]");
  CHECK_THROWS_WITH(r.numbers("c", 0, 9e15), "f.json: field 'c' has -7.25 outside [0, 9e+15]");
}

TEST_CASE("planning snakes heights across surfaces and lists every manual changeover") {
  const Bench b = load_bench(kFix + "/bench-sim.json");  // no Z axis: heights are manual
  const Sweep s = load_sweep(kFix + "/sweeps/demo.json");
  const Plan p = plan(s, b, "table", 0.56);
  REQUIRE(p.ok());
  REQUIRE(p.order.size() == 4);
  CHECK(p.order[0].surface == "table");
  CHECK(p.order[0].height_m == 0.40);
  CHECK(p.order[1].height_m == 0.56);
  CHECK(p.order[2].surface == "carpet");
  CHECK(p.order[2].height_m == 0.56);  // no height change at the swap
  CHECK(p.order[3].height_m == 0.40);
  std::size_t actions = 0;
  for (const auto& c : p.changeovers) actions += c.actions.size();
  CHECK(actions == 4);  // height, height, surface, height
  CHECK(p.changeovers.front().before == 0);
  // Duration: legs from the trapezoid plus fixed phases and the changeovers.
  const double leg = leg_duration(0.4, 0.6, b.stand.accel_mps2);
  CHECK(leg == Approx(0.4 / 0.6 + 0.6 / 2.0));
  CHECK(p.duration_s == Approx(4 * (1.0 + 0.5 + 2 * leg + 2.0) + 4 * 5.0));
}

TEST_CASE("planning refuses what the bench cannot do") {
  Bench b = load_bench(kFix + "/bench-sim.json");
  auto j = rig::protocols::read_json_file(kFix + "/sweeps/demo.json");
  j["profile"]["x_from_mm"] = -795;
  j["axes"]["speed_mps"] = {2.5};
  j["axes"]["thrust"] = {0.95};
  const Plan p = plan(sweep_from_json(j, "s.json"), b, "table", 0.56);
  CHECK_FALSE(p.ok());
  std::string all;
  for (const auto& x : p.problems) all += x + "\n";
  CHECK_THAT(all, Catch::Contains("outside the bench's soft limits"));
  CHECK_THAT(all, Catch::Contains("speed above the stand's"));
  CHECK_THAT(all, Catch::Contains("thrust above the bench limit"));
  CHECK(grade(0.004, {0.005, 0.03}) == Verdict::kPass);
  CHECK(grade(0.02, {0.005, 0.03}) == Verdict::kMarginal);
  CHECK(grade(NAN, {0.005, 0.03}) == Verdict::kFail);
}

TEST_CASE("odr_div 0 records each height with the fastest ODR whose record holds the echo") {
  PulseSpec p;
  p.odr_div = 0;
  CHECK(effective_odr_div(p, 0.56) == 2);  // echo at 286 samples (+40 tail) at ODR 2
  CHECK(effective_odr_div(p, 1.0) == 4);   // 510 at ODR 2, 255 at ODR 4
  CHECK(effective_odr_div(p, 3.0) == 8);   // fits none: the slowest
  p.odr_div = 4;
  CHECK(effective_odr_div(p, 0.2) == 4);  // a fixed ODR stays
}
