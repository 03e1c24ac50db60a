// GrblLinearStage against rig-sim's stand over the real pseudo-terminal: connect synchronised on
// the banner, homing, moves that complete when the motion ends, soft-limit refusal before anything
// is sent, error:N as Rejected, alarms fault the device, stalls time out, a vanished port is
// Disconnected. Every wait runs the io_context until the operation's completion fires.
#include <catch2/catch.hpp>

#include <boost/asio/io_context.hpp>

#include "io_harness.hpp"
#include "protocols/grbl_json.hpp"
#include "rig/devices/grbl_linear_stage.hpp"
#include "sim_process.hpp"

using namespace rig;

namespace {
const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

using Harness = rig::test::IoHarness;

/// The settings the simulated stand's EEPROM holds (fixtures/sim.json), as a bench expects them.
protocols::grbl::Settings sim_settings() {
  const auto j = protocols::read_json_file(kConfig);
  return protocols::grbl::settings_from_json(protocols::JsonReader(j.at("stand").at("settings"), kConfig));
}

devices::GrblConfig config(const test::SimProcess& sim) {
  devices::GrblConfig c;
  c.path = sim.path("stand");
  c.limits = {-800, 0, -400, 0, 90000};
  c.expected = sim_settings();
  return c;
}
}  // namespace

TEST_CASE("Grbl driver: connect, home, move, and the state follows") {
  test::SimProcess sim(kConfig);
  Harness h;
  devices::GrblLinearStage stand(h.io, config(sim));
  REQUIRE(h.wait([&](auto d) { stand.connect(d); }));
  CHECK(stand.lifecycle() == Lifecycle::kInactive);
  // Boots into Alarm (homing enabled): a move is refused before anything is sent.
  const Status refused = h.wait([&](auto d) { stand.move_to(-100, std::nullopt, 6000, d); });
  REQUIRE_FALSE(refused);
  CHECK(refused.error().code == Errc::kInvalidArgument);
  REQUIRE(h.wait([&](auto d) { stand.home(d); }, 60));
  CHECK(stand.lifecycle() == Lifecycle::kActive);
  REQUIRE(h.wait([&](auto d) { stand.move_to(-250, std::nullopt, 30000, d); }));
  // The driver's status polls report the end of the motion.
  h.until([&] { return stand.state().state == "Idle" && stand.state().x_mm == Approx(-250.0); });
  const auto t = test::control(sim.path("control"), {{"cmd", "truth"}});
  CHECK(t["x_m"].get<double>() == Approx(0.150).margin(1e-6));
  // Soft limits checked before sending; error:N comes back as Rejected with Grbl's reason.
  const Status out = h.wait([&](auto d) { stand.move_to(10, std::nullopt, 6000, d); });
  CHECK(out.error().code == Errc::kInvalidArgument);
  CHECK_THAT(out.error().message, Catch::Contains("outside the soft limits"));
  const Status bad = h.wait([&](auto d) { stand.command("G1 X-1 F-5", d); });
  CHECK(bad.error().code == Errc::kRejected);
  CHECK_THAT(bad.error().message, Catch::Contains("error:4"));
}

TEST_CASE("Grbl driver: an alarm mid-move fails it and faults the device") {
  test::SimProcess sim(kConfig);
  Harness h;
  devices::GrblLinearStage stand(h.io, config(sim));
  REQUIRE(h.wait([&](auto d) { stand.connect(d); }));
  REQUIRE(h.wait([&](auto d) { stand.home(d); }, 60));
  std::optional<Status> move;
  stand.move_to(-700, std::nullopt, 6000, [&](Status s) { move = std::move(s); });
  h.until([&] { return stand.state().state == "Run"; });  // the move is under way
  REQUIRE(test::control(sim.path("control"), {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit"}})["ok"]);
  h.until([&] { return move.has_value(); });
  CHECK(move->error().code == Errc::kRejected);
  CHECK_THAT(move->error().message, Catch::Contains("ALARM:1"));
  CHECK(stand.health().level == HealthLevel::kFaulted);
  // Recovery path: reset, then unlock.
  REQUIRE(h.wait([&](auto d) { stand.reset(d); }));
  CHECK(stand.lifecycle() == Lifecycle::kInactive);
}

TEST_CASE("Grbl driver: a stalled controller times out, a vanished port is Disconnected") {
  test::SimProcess sim(kConfig);
  Harness h;
  auto cfg = config(sim);
  cfg.command_timeout_s = 0.5;
  devices::GrblLinearStage stand(h.io, cfg);
  REQUIRE(h.wait([&](auto d) { stand.connect(d); }));
  REQUIRE(test::control(sim.path("control"), {{"cmd", "fault"}, {"device", "stand"}, {"kind", "stall"}})["ok"]);
  const Status t = h.wait([&](auto d) { stand.command("$I", d); });
  CHECK(t.error().code == Errc::kTimeout);
  CHECK(stand.health().level == HealthLevel::kDegraded);
  REQUIRE(test::control(sim.path("control"), {{"cmd", "fault"}, {"device", "stand"}, {"kind", "unstall"}})["ok"]);
  REQUIRE(test::control(sim.path("control"), {{"cmd", "fault"}, {"device", "stand"}, {"kind", "drop"}})["ok"]);
  const Status d = h.wait([&](auto done) { stand.command("$I", done); });
  REQUIRE_FALSE(d);
  CHECK((d.error().code == Errc::kDisconnected || d.error().code == Errc::kTimeout));
  h.until([&] { return stand.health().level == HealthLevel::kFaulted; });
}

TEST_CASE("Grbl driver: a feed hold mid-move is settled, and the next move runs") {
  test::SimProcess sim(kConfig);
  Harness h;
  devices::GrblLinearStage stand(h.io, config(sim));
  REQUIRE(h.wait([&](auto d) { stand.connect(d); }));
  REQUIRE(h.wait([&](auto d) { stand.home(d); }, 60));
  std::optional<Status> first;
  stand.move_to(-700, std::nullopt, 6000, [&](Status s) { first = std::move(s); });
  h.until([&] { return stand.state().state == "Run"; });
  stand.feed_hold();
  REQUIRE(first.has_value());
  CHECK(first->error().code == Errc::kCancelled);
  // Without the settle Grbl sits in Hold:0 with the old lines queued and this times out.
  REQUIRE(h.wait([&](auto d) { stand.move_to(-300, std::nullopt, 30000, d); }, 30));
  h.until([&] { return stand.state().state == "Idle"; });
  CHECK(stand.state().x_mm == Approx(-300.0));
  CHECK(stand.lifecycle() == Lifecycle::kActive);
  CHECK(stand.health().level == HealthLevel::kOk);
}

TEST_CASE("Grbl driver: a controller that rebooted on a lost EEPROM is refused, and write_settings restores it") {
  test::SimProcess sim(kConfig);
  Harness h;
  {
    devices::GrblLinearStage stand(h.io, config(sim));
    REQUIRE(h.wait([&](auto d) { stand.connect(d); }));
    REQUIRE(h.wait([&](auto d) { stand.home(d); }, 60));
    REQUIRE(test::control(sim.path("control"),
                          {{"cmd", "fault"}, {"device", "stand"}, {"kind", "reboot"}, {"eeprom_lost", true}})["ok"]);
    h.until([&] { return stand.lifecycle() == Lifecycle::kInactive; });  // the unasked-for banner
    const Status r = h.wait([&](auto d) { stand.reset(d); });
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error().message, Catch::Contains("error:7") && Catch::Contains("$110=500.000") &&
                                      Catch::Contains("$22=0 (homing cycle; wanted 1)"));
    CHECK(h.wait([&](auto d) { stand.home(d); }).error().code == Errc::kRejected);
    stand.close();
  }
  auto cfg = config(sim);
  cfg.write_settings = true;
  devices::GrblLinearStage stand(h.io, cfg);
  REQUIRE(h.wait([&](auto d) { stand.connect(d); }));
  CHECK(stand.settings().at(110) == Approx(90000));
  REQUIRE(h.wait([&](auto d) { stand.home(d); }, 60));
  REQUIRE(h.wait([&](auto d) { stand.move_to(-250, std::nullopt, 30000, d); }));
}
