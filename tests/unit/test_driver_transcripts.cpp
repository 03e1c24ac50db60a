// The Grbl stand and eval-kit drivers against scripted transcripts (no rig-sim): the byte
// sequences of protocols/docs/grbl-notes.md, tests/golden/grbl.errors_and_alarms.txt and
// protocols/docs/evalkit.md, with the faults a real port shows (silence, garbage, a vanished
// port). Plus the request queue's own guarantees. Every wait runs the io_context until the
// completion fires; timeouts are short per-request timeouts, never sleeps.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include <memory>
#include <optional>

#include "io_harness.hpp"
#include "protocols/evalkit.hpp"
#include "rig/devices/grbl_linear_stage.hpp"
#include "rig/devices/redswallow_kit.hpp"
#include "rig/devices/request_queue.hpp"
#include "scripted_stream.hpp"

using namespace rig;
using test::ScriptedStream;

namespace {
using Harness = test::IoHarness;

const std::string kBanner = "\r\nGrbl 1.1h ['$' for help]\r\n";
const std::string kLocked = "[MSG:'$H'|'$X' to unlock]\r\n";
const std::string kReset = "\x18";

std::string status(const char* state, double x) {
  return std::string("<") + state + "|MPos:" + protocols::grbl::format_number(x, 3) + ",0.000,0.000|FS:0,0>\r\n";
}

using protocols::grbl::Settings;
/// The bench's expected settings in these tests, and what the scripted controller holds unless a
/// test says otherwise.
const Settings kBenchSettings = {{20, 1}, {21, 1}, {22, 1}, {100, 80}, {110, 90000}, {120, 2000}, {130, 800}};
/// Grbl 1.1h's DEFAULTS_GENERIC for the same settings (grbl-notes.md §6).
const Settings kDefaults = {{20, 0}, {21, 0}, {22, 0}, {100, 250}, {110, 500}, {120, 10}, {130, 200}};

/// `$$` as Grbl prints it (without the ok).
std::string listing(const Settings& s) {
  std::string out;
  for (const auto& [n, v] : s) out += protocols::grbl::format_setting(n, v) + "\r\n";
  return out;
}

/// A stand whose port is a script; `x` and `state` are what its status polls report.
struct Stand {
  Harness h;
  ScriptedStream* port = nullptr;
  std::string state = "Alarm";
  double x = 0;
  std::unique_ptr<devices::GrblLinearStage> stand;

  explicit Stand(double command_timeout_s = 2.0, bool write_settings = false) {
    auto s = std::make_unique<ScriptedStream>(h.io);
    port = s.get();
    port->always("?", [this] { return status(state.c_str(), x); });
    devices::GrblConfig cfg;
    cfg.path = "/dev/ttyACM-stand";
    cfg.command_timeout_s = command_timeout_s;
    cfg.expected = kBenchSettings;
    cfg.write_settings = write_settings;
    stand = std::make_unique<devices::GrblLinearStage>(h.io, cfg, std::move(s));
  }
  Status wait(const std::function<void(devices::GrblLinearStage::Done)>& op) { return h.wait(op, 10); }
  /// A soft reset answered by `banner`, then the `$$` the driver reads after every banner.
  void expect_reset(const std::string& banner = kBanner + kLocked, const Settings& held = kBenchSettings) {
    port->expect(kReset, banner).expect("$$\n", listing(held) + "ok\r\n");
  }
  void connect() {
    expect_reset();
    REQUIRE(wait([&](auto d) { stand->connect(d); }));
  }
  void home() {
    port->expect("$H\n", "ok\r\n");
    REQUIRE(wait([&](auto d) { stand->home(d); }));
    state = "Idle";
  }
};

std::string unhex(std::string_view hex) {
  std::string out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
    out += static_cast<char>(std::stoi(std::string(hex.substr(i, 2)), nullptr, 16));
  return out;
}
// protocols/vectors/evalkit_v1.txt: A→B, log 3, slot 0, t = 12.345678 s, first sample 250,
// (q, i) = (100, -200), (-3, 4).
const std::string kFrame = unhex("a55a01012000030000014e61bc000000000050460000b90bfa0002000000640038fffdff04003e38");
const std::string kHello = "#rig hello proto=1 fw=batrig-kit-0.1.0 sensors=2 fop=A:175000,B:176250\r\n";

struct Kit {
  Harness h;
  ScriptedStream* port = nullptr;
  std::unique_ptr<devices::RedSwallowKit> kit;

  explicit Kit(double command_timeout_s = 2.0) {
    auto s = std::make_unique<ScriptedStream>(h.io);
    port = s.get();
    kit = std::make_unique<devices::RedSwallowKit>(h.io, std::move(s), "/dev/ttyACM-kit", 921600, command_timeout_s);
  }
  Status wait(const std::function<void(devices::RedSwallowKit::Done)>& op) { return h.wait(op, 10); }
  void connect() {
    port->expect("!stop\n", "#rig ok stop\r\n").expect("!hello\n", kHello);
    REQUIRE(wait([&](auto d) { kit->connect(d); }));
  }
};
}  // namespace

// --- Grbl ------------------------------------------------------------------------------------

TEST_CASE("Grbl transcript: connect on the banner, home, a move ends on the G4 barrier") {
  Stand s;
  // Bytes before the first banner are the tail of an earlier line, not garbage.
  s.expect_reset("F0,0>\r\n" + kBanner + kLocked);
  REQUIRE(s.wait([&](auto d) { s.stand->connect(d); }));
  CHECK(s.stand->lifecycle() == Lifecycle::kInactive);
  CHECK(s.stand->garbled_lines() == 0);
  s.h.until([&] { return s.stand->state().state == "Alarm"; });  // the status polls run

  s.home();
  CHECK(s.stand->lifecycle() == Lifecycle::kActive);
  s.port->expect("G90 G1 X-250.000 F30000\n", "ok\r\n").expect("G4 P0.01\n", "ok\r\n");
  REQUIRE(s.wait([&](auto d) { s.stand->move_to(-250, std::nullopt, 30000, d); }));
  CHECK(s.port->steps_left() == 0);
  CHECK(s.port->unexpected().empty());
  CHECK(s.stand->health().level == HealthLevel::kOk);
}

TEST_CASE("Grbl transcript: replies split at every byte are reassembled") {
  Stand s;
  s.port->split_replies(1);
  s.connect();
  s.home();
  CHECK(s.stand->lifecycle() == Lifecycle::kActive);
}

TEST_CASE("Grbl transcript: error:N fails the request with Grbl's reason, the next one goes out") {
  Stand s;
  s.connect();
  s.port->expect("G1 X-1 F-5\n", "error:4\r\n").expect("$G\n", "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\nok\r\n");
  const Status bad = s.wait([&](auto d) { s.stand->command("G1 X-1 F-5", d); });
  REQUIRE_FALSE(bad);
  CHECK(bad.error().code == Errc::kRejected);
  CHECK_THAT(bad.error().message, Catch::Contains("'G1 X-1 F-5': error:4") && Catch::Contains("Negative value"));
  CHECK(s.wait([&](auto d) { s.stand->command("$G", d); }));
  // A move refused before anything is sent: not homed.
  const Status refused = s.wait([&](auto d) { s.stand->move_to(-10, std::nullopt, 6000, d); });
  CHECK(refused.error().code == Errc::kInvalidArgument);
  CHECK(s.port->unexpected().empty());
}

TEST_CASE("Grbl transcript: a silent controller times the request out") {
  Stand s(0.05);
  s.connect();
  s.port->expect("$I\n");  // no reply
  const Status t = s.wait([&](auto d) { s.stand->command("$I", d); });
  REQUIRE_FALSE(t);
  CHECK(t.error().code == Errc::kTimeout);
  CHECK_THAT(t.error().message, Catch::Contains("no reply to '$I' within 0.050 s"));
  CHECK(s.stand->health().level == HealthLevel::kDegraded);
  CHECK(s.stand->needs_resync());
  // The queue moves on.
  s.port->expect("$X\n", "[MSG:Caution: Unlocked]\r\nok\r\n");
  CHECK(s.wait([&](auto d) { s.stand->unlock(d); }));
}

TEST_CASE("Grbl transcript: no banner after the soft reset fails connect") {
  Stand s;
  s.port->expect(kReset);  // silence: the 3 s banner wait, not the command timeout
  const Status t = s.wait([&](auto d) { s.stand->connect(d); });
  CHECK(t.error().code == Errc::kTimeout);
  CHECK(s.stand->health().level == HealthLevel::kFaulted);
}

TEST_CASE("Grbl transcript: garbage lines are counted and degrade health, without failing anything") {
  Stand s;
  s.connect();
  s.port->inject("G\x01\x02rbl\xff\r\n");
  s.h.until([&] { return s.stand->garbled_lines() == 1; });
  const Health h = s.stand->health();
  CHECK(h.level == HealthLevel::kDegraded);
  CHECK_THAT(h.reason, Catch::Contains("garbled line") && Catch::Contains("G??rbl?"));
  CHECK_FALSE(s.stand->needs_resync());
  s.port->expect("$G\n", "ok\r\n");
  CHECK(s.wait([&](auto d) { s.stand->command("$G", d); }));
}

TEST_CASE("Grbl transcript: an alarm mid-move fails it and faults the stand") {
  Stand s;
  s.connect();
  s.home();
  s.port->expect("G90 G1 X-700.000 F6000\n", "ok\r\n").expect("G4 P0.01\n");  // moving: no ok yet
  std::optional<Status> move;
  s.stand->move_to(-700, std::nullopt, 6000, [&](Status r) { move = std::move(r); });
  s.h.until([&] { return s.port->steps_left() == 0; });
  s.port->inject("ALARM:1\r\n[MSG:Reset to continue]\r\n");
  s.h.until([&] { return move.has_value(); });
  CHECK(move->error().code == Errc::kRejected);
  CHECK_THAT(move->error().message, Catch::Contains("ALARM:1"));
  CHECK(s.stand->health().level == HealthLevel::kFaulted);
  CHECK(s.stand->lifecycle() == Lifecycle::kInactive);
}

TEST_CASE("Grbl transcript: after ALARM:1 the soft reset waits for [MSG:Reset to continue]") {
  // Real Grbl discards a reset that arrives between the alarm and that message.
  Stand s;
  s.connect();
  s.home();
  s.port->inject("ALARM:1\r\n");
  s.h.until([&] { return s.stand->health().level == HealthLevel::kFaulted; });
  auto resets = [&] { return std::count(s.port->written().begin(), s.port->written().end(), kReset); };
  const auto before = resets();
  std::optional<Status> reset;
  s.stand->reset([&](Status r) { reset = std::move(r); });  // a driver that does not wait writes now
  CHECK(resets() == before);
  CHECK_FALSE(reset.has_value());
  s.expect_reset();
  s.port->inject("[MSG:Reset to continue]\r\n");
  s.h.until([&] { return reset.has_value(); });
  CHECK(reset->ok());
  CHECK(s.port->steps_left() == 0);
}

TEST_CASE("Grbl transcript: a controller that never says 'Reset to continue' still gets its reset") {
  Stand s;
  s.connect();
  s.port->inject("ALARM:2\r\n");
  s.h.until([&] { return s.stand->health().level == HealthLevel::kFaulted; });
  s.expect_reset();
  std::optional<Status> reset;
  s.stand->reset([&](Status r) { reset = std::move(r); });
  s.h.until([&] { return reset.has_value(); });  // after kCriticalMessageWaitS
  CHECK(reset->ok());
}

TEST_CASE("Grbl transcript: settings that differ from the bench fault the stand and refuse motion") {
  Stand s;
  Settings held = kBenchSettings;
  held[110] = 500;  // someone changed the max rate
  held[20] = 0;     // and turned soft limits off
  s.expect_reset(kBanner + kLocked, held);
  const Status c = s.wait([&](auto d) { s.stand->connect(d); });
  REQUIRE_FALSE(c);
  CHECK(c.error().code == Errc::kRejected);
  CHECK_THAT(c.error().message, Catch::Contains("$20=0 (soft limits; wanted 1)") &&
                                    Catch::Contains("$110=500.000 (X max rate (mm/min); wanted 90000.000)"));
  CHECK(s.stand->lifecycle() == Lifecycle::kInactive);  // connected, but it will not move
  CHECK(s.stand->health().level == HealthLevel::kFaulted);
  CHECK(s.stand->settings().at(110) == 500);
  const auto written = s.port->written().size();
  const Status home = s.wait([&](auto d) { s.stand->home(d); });
  CHECK(home.error().code == Errc::kRejected);
  CHECK_THAT(home.error().message, Catch::Contains("$110=500.000") && Catch::Contains("motion refused"));
  const auto sent = [&] {
    std::vector<std::string> w(s.port->written().begin() + static_cast<long>(written), s.port->written().end());
    w.erase(std::remove(w.begin(), w.end(), "?"), w.end());
    return w;
  };
  CHECK(sent().empty());  // no $H went out
  // The technician sets them right; the next reset reads them back and the stand may move again.
  s.expect_reset();
  REQUIRE(s.wait([&](auto d) { s.stand->reset(d); }));
  s.home();
  CHECK(s.stand->health().level == HealthLevel::kOk);
}

TEST_CASE("Grbl transcript: a controller that rebooted with a lost EEPROM (error:7) is refused, naming it") {
  Stand s;
  s.connect();
  s.home();
  // Power-up after a brown-out: error:7, the defaults listed, the banner; nobody asked for it.
  s.port->inject("error:7\r\n" + listing(kDefaults) + kBanner);
  s.h.until([&] { return s.stand->lifecycle() == Lifecycle::kInactive; });
  CHECK_THAT(s.stand->health().reason, Catch::Contains("reset unexpectedly"));
  s.expect_reset(kBanner, kDefaults);
  const Status r = s.wait([&](auto d) { s.stand->reset(d); });
  REQUIRE_FALSE(r);
  CHECK_THAT(r.error().message, Catch::Contains("error:7 (EEPROM read failed") &&
                                    Catch::Contains("$100=250.000 (X steps/mm; wanted 80.000)") &&
                                    Catch::Contains("$22=0 (homing cycle; wanted 1)"));
  CHECK(s.wait([&](auto d) { s.stand->unlock(d); }).error().code == Errc::kRejected);
}

TEST_CASE("Grbl transcript: with write_settings the driver writes what differs ($22 first) and reads it back") {
  Stand s(2.0, true);
  s.port->expect(kReset, kBanner).expect("$$\n", listing(kDefaults) + "ok\r\n");
  // $20=1 needs homing on (error:10 otherwise): $22 goes first.
  for (const char* line :
       {"$22=1\n", "$20=1\n", "$21=1\n", "$100=80.000\n", "$110=90000.000\n", "$120=2000.000\n", "$130=800.000\n"})
    s.port->expect(line, "ok\r\n");
  s.port->expect("$$\n", listing(kBenchSettings) + "ok\r\n");
  REQUIRE(s.wait([&](auto d) { s.stand->connect(d); }));
  CHECK(s.port->steps_left() == 0);
  CHECK(s.port->unexpected().empty());
  CHECK(s.stand->health().level == HealthLevel::kOk);
}

TEST_CASE("Grbl transcript: after a feed hold the driver settles the controller before the next move") {
  Stand s;
  s.connect();
  s.home();
  s.state = "Run";
  s.port->expect("G90 G1 X-700.000 F6000\n", "ok\r\n").expect("G4 P0.01\n");  // moving
  std::optional<Status> first, second;
  s.stand->move_to(-700, std::nullopt, 6000, [&](Status r) { first = std::move(r); });
  s.h.until([&] { return s.port->steps_left() == 0; });
  s.port->expect("!");
  s.stand->feed_hold();
  REQUIRE(first.has_value());
  CHECK(first->error().code == Errc::kCancelled);
  CHECK_THAT(s.stand->health().reason, Catch::Contains("settling after a feed hold"));
  CHECK_FALSE(s.stand->needs_resync());
  // Asked for while Grbl still holds the old lines: it must not go out before the reset.
  s.x = -350;
  s.stand->move_to(-200, std::nullopt, 6000, [&](Status r) { second = std::move(r); });
  s.h.until([&] { return s.stand->state().state == "Run"; });
  CHECK(s.port->unexpected().empty());
  s.expect_reset(kBanner);  // from Hold:0: no alarm, no lock, position kept
  s.port->expect("G90 G1 X-200.000 F6000\n", "ok\r\n").expect("G4 P0.01\n", "ok\r\n");
  s.state = "Hold:0";
  s.h.until([&] { return second.has_value(); });
  CHECK(second->ok());
  CHECK(s.port->steps_left() == 0);
  CHECK(s.port->unexpected().empty());
  CHECK(s.stand->lifecycle() == Lifecycle::kActive);
  CHECK(s.stand->health().level == HealthLevel::kOk);
}

TEST_CASE("Grbl transcript: a move's timeout follows from the distance and the controller's $110 and $120") {
  Stand s;
  Settings slow = kBenchSettings;
  slow[110] = 6000;  // 100 mm/s
  slow[120] = 200;   // mm/s²
  s.stand = nullptr;
  auto port = std::make_unique<ScriptedStream>(s.h.io);
  s.port = port.get();
  s.port->always("?", [&] { return status("Idle", 0); });
  devices::GrblConfig cfg;
  cfg.path = "/dev/ttyACM-stand";
  s.stand = std::make_unique<devices::GrblLinearStage>(s.h.io, cfg, std::move(port));  // nothing expected
  s.expect_reset(kBanner, slow);
  REQUIRE(s.wait([&](auto d) { s.stand->connect(d); }));
  // 500 mm at F90000 runs at $110: 0.5 s ramps (50 mm) and 4.5 s cruise, 5.5 s; ×1.25 + 2 s.
  CHECK(s.stand->motion_timeout_s(-500, std::nullopt, 90000) == Approx(8.875));
  // 10 mm never reaches the rate: 2·sqrt(d/a) = 0.447 s.
  CHECK(s.stand->motion_timeout_s(-10, std::nullopt, 90000) == Approx(2 * std::sqrt(10.0 / 200) * 1.25 + 2));
  // A slower feed than $110 is what limits it.
  CHECK(s.stand->motion_timeout_s(-500, std::nullopt, 3000) == Approx((500.0 / 50 + 50.0 / 200) * 1.25 + 2));
}

TEST_CASE("Grbl transcript: a vanished port fails everything pending as Disconnected") {
  Stand s;
  s.connect();
  s.home();
  s.port->expect("G90 G1 X-100.000 F6000\n");  // never answered
  std::optional<Status> move, queued;
  s.stand->move_to(-100, std::nullopt, 6000, [&](Status r) { move = std::move(r); });
  s.stand->command("$G", [&](Status r) { queued = std::move(r); });
  s.h.until([&] { return s.port->steps_left() == 0; });
  s.port->drop();
  s.h.until([&] { return move && queued; });
  CHECK(move->error().code == Errc::kDisconnected);
  CHECK(queued->error().code == Errc::kDisconnected);
  CHECK(s.stand->health().level == HealthLevel::kFaulted);
  CHECK(s.stand->lifecycle() == Lifecycle::kUnconfigured);
  const Status after = s.wait([&](auto d) { s.stand->command("$G", d); });
  CHECK(after.error().code == Errc::kDisconnected);
}

TEST_CASE("Grbl transcript: a reply after the driver is gone does nothing") {
  Stand s;
  s.connect();
  s.port->expect("$I\n", "[VER:1.1h.20190830:]\r\nok\r\n");
  bool called = false;
  s.stand->command("$I", [&](Status) { called = true; });
  s.stand.reset();  // the reply is already posted to the io_context
  s.h.io.restart();
  s.h.io.poll();
  CHECK_FALSE(called);
}

// --- eval kit ----------------------------------------------------------------------------------

TEST_CASE("kit transcript: connect, configure, a counted binary stream") {
  Kit k;
  k.connect();
  REQUIRE(k.kit->identity().sensors.size() == 2);
  CHECK(k.kit->identity().sensors[1].second == 176250u);
  CHECK(k.kit->lifecycle() == Lifecycle::kInactive);

  k.port->expect("!mode binary\n", "#rig ok mode\r\n")
      .expect("!cfg odr=2 samples=340 first=0 count=0\n", "#rig ok cfg\r\n")
      .expect("!seq AB,BA\n", "#rig ok seq\r\n")
      .expect("!timing\n", "#rig timing min_gap_us=4993 overhead_us=1213 link_Bps=92160 record_bytes=352\r\n");
  REQUIRE(k.wait([&](auto d) { k.kit->configure(devices::KitSettings{}, d); }));
  CHECK(k.kit->timing().min_gap_us == 4993u);

  k.port->split_replies(7);  // frames and lines cut anywhere
  k.port->expect("!start count=1\n", "#rig ok start\r\n" + kFrame + kFrame + "#rig done records=2\r\n");
  std::vector<devices::KitRecord> got;
  std::optional<uint64_t> done;
  k.kit->on_stream_end([&](uint64_t n) { done = n; });
  REQUIRE(k.wait([&](auto d) {
    k.kit->start(
        1, std::nullopt, [&](const devices::KitRecord& r) { got.push_back(r); }, d);
  }));
  CHECK(k.kit->lifecycle() == Lifecycle::kActive);
  k.h.until([&] { return done.has_value(); });
  REQUIRE(got.size() == 2);
  CHECK(*done == 2);
  CHECK(got[0].time_us == 12345678u);
  CHECK(got[0].first_sample == 250);
  REQUIRE(got[0].record.iq.size() == 2);
  CHECK(got[0].record.iq[0] == protocols::IqSample{100, -200});
  CHECK(k.kit->stats().records == 2);
  CHECK(k.kit->stats().bad_frames == 0);
  CHECK(k.port->unexpected().empty());
}

TEST_CASE("kit transcript: '#rig err N' fails the request with the kit's code and reason") {
  Kit k;
  k.connect();
  devices::KitSettings fast;
  fast.sequence = {{0, 1, 1000}, {1, 0, 1000}};
  k.port->expect("!mode binary\n", "#rig ok mode\r\n")
      .expect("!cfg odr=2 samples=340 first=0 count=0\n", "#rig ok cfg\r\n")
      .expect("!seq AB@1000,BA@1000\n",
              "#rig err 6 slot 1 gap 1000 us < minimum 5793 us (record 3885 us + kit overhead 1906 us)\r\n");
  const Status refused = k.wait([&](auto d) { k.kit->configure(fast, d); });
  REQUIRE_FALSE(refused);
  CHECK(refused.error().code == Errc::kRejected);
  CHECK_THAT(refused.error().message, Catch::Contains("'!seq AB@1000,BA@1000': err 6 slot 1 gap 1000 us"));
  CHECK(k.port->steps_left() == 0);  // nothing after the refusal: no !timing
  CHECK(k.port->unexpected().empty());
  // An unparsable reply is Transient.
  k.port->expect("!stop\n", "#rig what\r\n");
  CHECK(k.wait([&](auto d) { k.kit->stop(d); }).error().code == Errc::kTransient);
}

TEST_CASE("kit transcript: a silent kit times the request out") {
  Kit k(0.05);
  k.port->expect("!stop\n");  // no reply
  const Status t = k.wait([&](auto d) { k.kit->connect(d); });
  REQUIRE_FALSE(t);
  CHECK(t.error().code == Errc::kTimeout);
  CHECK_THAT(t.error().message, Catch::Contains("no reply to '!stop' within 0.05 s"));
  CHECK(k.kit->needs_resync());
  CHECK(k.port->written() == std::vector<std::string>{"!stop\n"});  // !hello never went out
}

TEST_CASE("kit transcript: corrupt frames and garbled lines are counted, the stream goes on") {
  Kit k;
  k.connect();
  std::string bad = kFrame;
  bad[30] = static_cast<char>(bad[30] ^ 0x10);  // a sample bit flipped: the CRC fails
  std::vector<devices::KitRecord> got;
  k.port->expect("!start\n", "#rig ok start\r\n" + bad + kFrame + "chlog, 1, x\r\n" + kFrame);
  REQUIRE(k.wait([&](auto d) {
    k.kit->start(
        std::nullopt, std::nullopt, [&](const auto& r) { got.push_back(r); }, d);
  }));
  k.h.until([&] { return got.size() == 2; });
  CHECK(k.kit->stats().bad_frames >= 1);  // the CRC failure, and the resynchronisation after it
  CHECK(k.kit->stats().records == 2);
  CHECK(k.kit->stats().bad_lines == 1);
  CHECK(k.kit->health().level == HealthLevel::kDegraded);
  CHECK_FALSE(k.kit->needs_resync());
}

TEST_CASE("kit transcript: a vanished port fails everything pending as Disconnected") {
  Kit k;
  k.connect();
  k.port->expect("!stop\n");  // never answered
  std::optional<Status> stop, configure;
  k.kit->stop([&](Status s) { stop = std::move(s); });
  k.kit->configure(devices::KitSettings{}, [&](Status s) { configure = std::move(s); });
  k.h.until([&] { return k.port->steps_left() == 0; });
  k.port->drop();
  k.h.until([&] { return stop && configure; });
  CHECK(stop->error().code == Errc::kDisconnected);
  CHECK(configure->error().code == Errc::kDisconnected);
  CHECK(k.kit->health().level == HealthLevel::kFaulted);
  CHECK(k.kit->lifecycle() == Lifecycle::kUnconfigured);
}

// --- the request queue ---------------------------------------------------------------------------

TEST_CASE("request queue: resends, then a timeout, and a late reply finds nobody") {
  Harness h;
  int timeouts = 0, sends = 0;
  devices::RequestQueue<int> q(h.io, [&](const auto& r) {
    ++timeouts;
    return Error{Errc::kTimeout, "no reply to " + r.label};
  });
  std::optional<Result<int>> got;
  q.push({"ping", [&] { ++sends; }, 0.01, 2, {}, [&](Result<int> r) { got = std::move(r); }});
  h.until([&] { return got.has_value(); }, 5);
  CHECK(sends == 3);
  CHECK(timeouts == 1);
  CHECK(got->error().message == "no reply to ping");
  CHECK_FALSE(q.complete(7));
}

TEST_CASE("request queue: match, fail_all, and an owner destroyed by a completion") {
  Harness h;
  auto q = std::make_unique<devices::RequestQueue<int>>(h.io, [](const auto&) { return Error{Errc::kTimeout, ""}; });
  std::vector<std::string> log;
  q->push({"even", [] {}, 5, 0, [](int v) { return v % 2 == 0; },
           [&](Result<int> r) {
             log.push_back("even " + std::to_string(*r));
             q.reset();  // the owner goes away inside its own completion
           }});
  q->push({"next", [] {}, 5, 0, {}, [&](Result<int>) { log.push_back("next"); }});
  CHECK_FALSE(q->offer(3));  // not a match
  CHECK(q->offer(4));
  CHECK(log == std::vector<std::string>{"even 4"});
  CHECK(q == nullptr);

  devices::RequestQueue<int> q2(h.io, [](const auto&) { return Error{Errc::kTimeout, ""}; });
  int failed = 0;
  for (int i = 0; i < 3; ++i) q2.push({"r", [] {}, 0.01, 0, {}, [&](Result<int> r) { failed += !r; }});
  q2.fail_all(Error{Errc::kCancelled, "closed"});
  CHECK(failed == 3);
  h.io.restart();
  h.io.poll();  // the cancelled timer's handler runs now, and stays silent
  CHECK(failed == 3);
  CHECK_FALSE(q2.complete(1));
}
