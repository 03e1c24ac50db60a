// The Crazyradio code path without hardware: CrtpDrone over CrazyradioLink over the simulated
// dongle, whose air reaches rig-sim's Crazyflie radio. The dongle's firmware behaviour (stalls,
// the status byte without an ACK, no IN transfer with continuous carrier on); the driver's
// connect, telemetry and thrust with safelink; a mistuned link named; and the motor safety
// under 30 % loss on the air (no spurious lock, no duplicated or lost log packet, the watchdog
// still locks the drone when the host dies) and with the radio gone.
#include <catch2/catch.hpp>

#include <set>

#include "io_harness.hpp"
#include "protocols/crazyradio.hpp"
#include "rig/devices/crazyradio_link.hpp"
#include "rig/devices/crtp_drone.hpp"
#include "sim_process.hpp"

using namespace rig;
namespace cr = protocols::crazyradio;

namespace {
const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";
const std::string kUri = "radio://0/80/2M/E7E7E7E7E7";
using Harness = test::IoHarness;

nlohmann::json truth(const test::SimProcess& sim) {
  return test::control(sim.path("control"), {{"cmd", "truth"}});
}
double thrust(const test::SimProcess& sim) {
  return truth(sim)["thrust"].get<double>();
}
int supervisor(const test::SimProcess& sim) {
  return truth(sim)["cf_supervisor"].get<int>();
}
void radio_loss(const test::SimProcess& sim, double f) {
  test::control(sim.path("control"),
                {{"cmd", "fault"}, {"device", "crazyflie"}, {"kind", "radio-loss"}, {"fraction", f}});
}

std::unique_ptr<devices::CrtpDrone> radio_drone(Harness& h, const test::SimProcess& sim,
                                                const std::string& uri = kUri) {
  auto link = devices::make_crtp_link(h.io, uri, sim.path("crazyradio"));
  REQUIRE(link);
  return std::make_unique<devices::CrtpDrone>(h.io, std::move(link.value()));
}

// What a completion-style dongle call reports, run to completion on the harness.
template <class R, class Op>
R run(Harness& h, Op op) {
  std::optional<R> r;
  op([&](R x) { r = std::move(x); });
  h.until([&] { return r.has_value(); }, 5);
  return *r;
}

}  // namespace

TEST_CASE("the simulated dongle behaves as the Crazyradio firmware does") {
  Harness h;
  // Nothing listens on the air: every attempt is lost, so the IN transfer is the bare status 0.
  auto d = devices::make_simulated_dongle(h.io, "127.0.0.1", 1);
  const auto info = d->open();
  REQUIRE(info);
  CHECK(info->bcd_device >= cr::kMinFirmwareBcd);
  CHECK(run<Status>(h, [&](auto cb) { d->control(cr::set_channel(80), cb); }));
  CHECK(run<Status>(h, [&](auto cb) { d->control(cr::set_channel(126), cb); }));  // ignored, not stalled
  auto bad = cr::set_address(cr::kDefaultAddress);
  bad.data.resize(4);
  const Status stalled = run<Status>(h, [&](auto cb) { d->control(bad, cb); });
  REQUIRE_FALSE(stalled);
  CHECK(stalled.error().code == Errc::kRejected);
  CHECK_THAT(stalled.error().message, Catch::Contains("stalled (an address is 5 bytes)"));
  cr::Setup unknown;
  unknown.request = 0x42;
  CHECK(run<Status>(h, [&](auto cb) { d->control(unknown, cb); }).error().code == Errc::kRejected);
  const auto none = run<Result<std::string>>(h, [&](auto cb) { d->transfer("\xff", cb); });
  REQUIRE(none);
  CHECK(*none == std::string(1, '\0'));
  // Continuous carrier: the firmware stops handling packets, no IN transfer comes.
  REQUIRE(run<Status>(h, [&](auto cb) { d->control(cr::set_cont_carrier(true), cb); }));
  const auto hung = run<Result<std::string>>(h, [&](auto cb) { d->transfer("\xff", cb); });
  REQUIRE_FALSE(hung);
  CHECK(hung.error().code == Errc::kTimeout);
}

TEST_CASE("drone driver over the radio: connect, telemetry, thrust, safelink and link quality") {
  test::SimProcess sim(kConfig);
  Harness h;
  auto cf = radio_drone(h, sim);
  REQUIRE(h.wait([&](auto d) { cf->connect(d); }));
  CHECK(cf->has_log("motion.squal"));
  std::vector<devices::TelemetrySample> tel;
  REQUIRE(h.wait([&](auto d) {
    cf->start_log(
        1, {"stateEstimate.vx", "range.zrange"}, 10, [&](const devices::TelemetrySample& s) { tel.push_back(s); }, d);
  }));
  h.until([&] { return tel.size() >= 100; });
  CHECK(tel.back().values[1].second == Approx(560).margin(10));
  CHECK(tel[50].t_drone_s - tel[49].t_drone_s == Approx(0.010).margin(0.003));
  cf->spin(0.5);
  h.until([&] { return thrust(sim) > 0.49; });
  const auto q = cf->link_quality();
  REQUIRE(q);
  CHECK(q->safelink);
  CHECK(q->uri == kUri);
  CHECK_THAT(q->dongle, Catch::Contains("simulated Crazyradio PA"));
  CHECK(q->transfers > 100);
  CHECK(q->ack_rate() > 0.99);  // no loss configured: only the first packets before the Crazyflie booted
  CHECK(q->power_detected == q->acked);
  CHECK(q->dropped == 0);
  const auto air = truth(sim)["cf_radio"];
  CHECK(air["mistuned"] == 0);
  CHECK(air["downlink_dropped"] == 0);
  cf->stop_motors();
  h.until([&] { return thrust(sim) == 0.0; }, 5);
}

TEST_CASE("a link tuned to another channel gets no ACK and says what to check") {
  test::SimProcess sim(kConfig);
  Harness h;
  auto cf = radio_drone(h, sim, "radio://0/81/2M/E7E7E7E7E7");
  const Status s = h.wait([&](auto d) { cf->connect(d); });
  REQUIRE_FALSE(s);
  CHECK(s.error().code == Errc::kTimeout);
  h.until([&] { return cf->health().level == HealthLevel::kFaulted; });
  CHECK_THAT(cf->health().reason, Catch::Contains("radio://0/81/2M/E7E7E7E7E7: no ACK from the Crazyflie"));
  CHECK_THAT(cf->health().reason, Catch::Contains("on this channel, rate and address"));
  CHECK(cf->link_quality()->acked == 0);
  CHECK(truth(sim)["cf_radio"]["mistuned"].get<int>() > 0);
}

TEST_CASE("30 % loss on the air: the motors keep running, log data comes once each, the watchdog still locks") {
  test::SimProcess sim(kConfig);
  radio_loss(sim, 0.3);
  Harness h;
  auto cf = radio_drone(h, sim);
  REQUIRE(h.wait([&](auto d) { cf->connect(d); }, 60));
  std::vector<double> stamps;
  REQUIRE(h.wait([&](auto d) {
    cf->start_log(
        1, {"range.zrange"}, 10, [&](const devices::TelemetrySample& s) { stamps.push_back(s.t_drone_s); }, d);
  }));
  cf->spin(0.5);
  h.until([&] { return thrust(sim) > 0.49; });
  // Three seconds of the drone's clock: the e-stop watchdog (1 s) never starves, the supervisor
  // never locks, and every 10 ms log packet arrives exactly once and in order (a lost one would
  // leave a 20 ms step, a duplicate a 0 ms one; the block's own jitter is a few ms).
  const std::size_t from = stamps.size();
  h.until([&] {
    CHECK(thrust(sim) > 0.49);
    return stamps.size() > from + 300;
  });
  CHECK((supervisor(sim) & protocols::crtp::supervisor::kLocked) == 0);
  std::set<long> ms;
  for (std::size_t i = from; i < stamps.size(); ++i) {
    ms.insert(std::lround(stamps[i] * 1000));
    if (i > from) CHECK(stamps[i] - stamps[i - 1] == Approx(0.010).margin(0.005));
  }
  CHECK(ms.size() == stamps.size() - from);  // no duplicate (safelink)
  const auto q = *cf->link_quality();
  CHECK(q.safelink);
  CHECK(q.ack_rate() < 0.99);  // the loss was real
  CHECK(q.ack_rate() > 0.80);  // 49 % per attempt, 4 attempts (ARC 3): about 93 % of transfers
  CHECK(q.retries > 0);
  CHECK(cf->health().level == HealthLevel::kOk);  // lossy, but the link keeps up
  // Most packets lost: the setpoints still get through, late; the driver says the link is poor.
  radio_loss(sim, 0.7);
  h.until([&] { return cf->health().level == HealthLevel::kDegraded; });
  CHECK_THAT(cf->health().reason, Catch::Contains("radio link poor") && Catch::Contains("packets acknowledged"));
  CHECK((supervisor(sim) & protocols::crtp::supervisor::kLocked) == 0);
  radio_loss(sim, 0.3);
  // The host dies: the e-stop watchdog locks the drone within its second, loss or not.
  cf.reset();
  h.until([&] { return thrust(sim) == 0.0; }, 5);
  CHECK(supervisor(sim) == 0x244);
}

TEST_CASE("the radio goes dead with the motors on: the watchdog locks the drone, the driver says the link is lost") {
  test::SimProcess sim(kConfig);
  Harness h;
  auto cf = radio_drone(h, sim);
  REQUIRE(h.wait([&](auto d) { cf->connect(d); }));
  REQUIRE(h.wait([&](auto d) { cf->start_log(1, {"range.zrange"}, 10, nullptr, d); }));
  cf->spin(0.5);
  h.until([&] { return thrust(sim) > 0.49; });
  radio_loss(sim, 1.0);
  h.until([&] { return thrust(sim) == 0.0; }, 5);
  CHECK(supervisor(sim) == 0x244);
  h.until([&] { return cf->health().level == HealthLevel::kFaulted; });
  CHECK_THAT(cf->health().reason, Catch::Contains("crazyflie: "));
}
