// NatNetMocapSource and CrtpDrone against rig-sim over real UDP: mocap frames in the rig frame,
// a missing rigid body named; the drone's cflib-style connect, parameters, a log block, thrust
// through RPYT setpoints, and the safety net: when the driver goes silent (as if rigd died) the
// firmware's e-stop watchdog locks the drone and its motors stop.
#include <catch2/catch.hpp>

#include <boost/asio/io_context.hpp>

#include "io_harness.hpp"
#include "rig/devices/crtp_drone.hpp"
#include "rig/devices/natnet_mocap_source.hpp"
#include "sim_process.hpp"

using namespace rig;

namespace {
const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

using Harness = rig::test::IoHarness;

uint16_t port(const std::string& hp) {
  return static_cast<uint16_t>(std::stoi(hp.substr(hp.find(':') + 1)));
}
double truth(const test::SimProcess& sim, const char* k) {
  return test::control(sim.path("control"), {{"cmd", "truth"}})[k].get<double>();
}
}  // namespace

TEST_CASE("mocap driver: server info, the rigid body, frames in the rig frame") {
  test::SimProcess sim(kConfig);
  Harness h;
  devices::NatNetMocapSource mocap(h.io, "127.0.0.1", port(sim.path("natnet")), 1);
  std::vector<devices::MocapSample> got;
  mocap.set_sink([&](const devices::MocapSample& s) { got.push_back(s); });
  REQUIRE(h.wait([&](auto d) { mocap.connect(d); }));
  CHECK(mocap.body_name() == "batdeck");
  CHECK(mocap.server().natnet_version == protocols::natnet::Version{4, 1, 0, 0});  // Motive 3.1's stream
  h.until([&] { return got.size() >= 30; });
  CHECK(got.back().pos[2] == Approx(0.56 + 0.015 + 0.03).margin(0.003));  // z up
  CHECK(got.back().pos[0] == Approx(truth(sim, "x_m")).margin(0.003));
  CHECK(got[1].t_exposure_s - got[0].t_exposure_s == Approx(1.0 / 120).margin(1e-6));
  CHECK(mocap.health().level == HealthLevel::kOk);

  devices::NatNetMocapSource wrong(h.io, "127.0.0.1", port(sim.path("natnet")), 7);
  const Status s = h.wait([&](auto d) { wrong.connect(d); });
  REQUIRE_FALSE(s);
  CHECK_THAT(s.error().message, Catch::Contains("no rigid body with id 7 (server has 1 'batdeck')"));
}

TEST_CASE("drone driver: connect, params, telemetry, thrust, and the watchdog when the host dies") {
  test::SimProcess sim(kConfig);
  Harness h;
  auto cf = std::make_unique<devices::CrtpDrone>(h.io, "127.0.0.1", port(sim.path("crtp_udp")));
  REQUIRE(h.wait([&](auto d) { cf->connect(d); }));
  CHECK(cf->has_log("motion.squal"));
  CHECK(cf->has_param("motorPowerSet.enable"));
  const Status ro = h.wait([&](auto d) { cf->set_param("deck.bcFlow2", 0, d); });
  CHECK(ro.error().code == Errc::kInvalidArgument);
  REQUIRE(h.wait([&](auto d) { cf->set_param("motorPowerSet.enable", 0, d); }));
  std::vector<devices::TelemetrySample> tel;
  REQUIRE(h.wait([&](auto d) {
    cf->start_log(
        1, {"stateEstimate.vx", "range.zrange", "motion.squal", "gyro.y"}, 10,
        [&](const devices::TelemetrySample& s) { tel.push_back(s); }, d);
  }));
  h.until([&] { return tel.size() >= 20; });
  CHECK(tel.back().values.size() == 4);
  CHECK(tel.back().values[1].second == Approx(560).margin(10));  // zrange in mm
  CHECK(tel[10].t_drone_s - tel[9].t_drone_s == Approx(0.010).margin(0.003));
  const Status too_big = h.wait([&](auto d) {
    cf->start_log(2, {"acc.x", "acc.y", "acc.z", "gyro.x", "gyro.y", "gyro.z", "pm.vbat"}, 10, nullptr, d);
  });
  CHECK(too_big.error().code == Errc::kInvalidArgument);

  CHECK(static_cast<int>(truth(sim, "cf_supervisor")) == 0x20E);  // idle: armed, can fly
  cf->spin(0.5);
  h.until([&] { return truth(sim, "thrust") > 0.49; });
  CHECK(truth(sim, "thrust") == Approx(0.5).margin(0.01));
  // Stopped as Bitcraze's scripts stop: stop setpoint, then the high-level commander's null
  // setpoints keep the supervisor's watchdog fed. The drone lands (isFlying clears 2 s after the
  // motors) instead of locking, as it did when the stop left RPYT at priority and then went quiet.
  cf->stop_motors();
  h.until([&] { return truth(sim, "thrust") == 0.0; }, 5);
  h.until([&] { return (static_cast<int>(truth(sim, "cf_supervisor")) & 0x50) != 0x10; }, 10);
  CHECK(static_cast<int>(truth(sim, "cf_supervisor")) == 0x20E);  // not flying, not locked
  cf->spin(0.5);                                                  // and it takes the commander back
  h.until([&] { return truth(sim, "thrust") > 0.49; });
  // The host dies: no more setpoints, no more watchdog refreshes.
  cf.reset();
  h.until([&] { return truth(sim, "thrust") == 0.0; }, 5);
  const auto bits = static_cast<int>(truth(sim, "cf_supervisor"));
  // Locked by the e-stop watchdog, and disarmed on entering Locked: auto-arm | locked | no
  // trajectory (supervisor.c updateLogData).
  CHECK(bits == 0x244);
}
