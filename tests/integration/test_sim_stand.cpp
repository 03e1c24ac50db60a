// The simulated Grbl stand over its real pseudo-terminal: the golden transcript, status grammar,
// homing, motion physics, feed hold and resume, hard limits and faults. Synchronised on replies.
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

#include "protocols/grbl.hpp"
#include "sim_process.hpp"

using namespace rig;
namespace g = protocols::grbl;

namespace {

const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

std::string unescape(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '\\' || i + 1 >= s.size()) {
      out += s[i];
      continue;
    }
    const char c = s[++i];
    if (c == 'r')
      out += '\r';
    else if (c == 'n')
      out += '\n';
    else if (c == '\\')
      out += '\\';
    else if (c == 'x') {
      out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    }
  }
  return out;
}

// Sends a line and waits for the reply that ends with ok or error:N.
std::string send(test::SerialClient& s, const std::string& line) {
  s.write(line + "\n");
  return s.read_until([](const std::string& b) {
    return b.size() >= 4 && b.compare(b.size() - 4, 4, "ok\r\n") == 0
               ? true
               : b.find("error:") != std::string::npos && b.back() == '\n';
  });
}

g::Status status(test::SerialClient& s) {
  s.write("?");
  const std::string r = s.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  const auto st = g::parse_status(r.substr(r.find('<')));
  REQUIRE(st);
  return *st;
}

// Drains what the stand printed before we connected (its paced power-up banner): bytes arrive in
// order, so everything before the reply to '?' is stale. Then a soft reset, synchronised on the
// lock message.
void reset_and_sync(test::SerialClient& s) {
  s.write("?");
  s.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  s.write("\x18");
  s.read_line_with("unlock");
}

// Polls status until `pred` holds (each poll waits for its reply).
g::Status poll_until(test::SerialClient& s, const std::function<bool(const g::Status&)>& pred, int max_polls = 2000) {
  g::Status st;
  for (int i = 0; i < max_polls; ++i) {
    st = status(s);
    if (pred(st)) return st;
  }
  FAIL("status never reached the expected condition; last state " << st.state);
  return st;
}

}  // namespace

TEST_CASE("stand replays the golden Grbl transcript byte for byte") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  std::ifstream in(std::string(RIG_SOURCE_DIR) + "/tests/golden/grbl.errors_and_alarms.txt");
  REQUIRE(in);
  stand.write("?");  // drain the paced power-up banner (see reset_and_sync)
  stand.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    if (line.rfind(">> ", 0) == 0) {
      stand.write(unescape(line.substr(3)));
      continue;
    }
    if (line.rfind("<< ", 0) != 0) continue;
    const std::string want = unescape(line.substr(3));
    const std::string got = stand.read_until([&](const std::string& b) { return b.size() >= want.size(); });
    INFO("exchange " << ++n << ": expected " << line.substr(3));
    CHECK(got == want);
  }
  CHECK(n >= 39);  // every exchange in the file ran
}

TEST_CASE("homing finds the switch and leaves the carriage at minus the pull-off") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  reset_and_sync(stand);
  CHECK_THAT(send(stand, "$H"), Catch::EndsWith("ok\r\n"));
  const auto st = status(stand);
  CHECK(st.state == "Idle");
  CHECK(st.pos[0] == Approx(-2.0));
  // After homing, MPos is physical: the rail centre (-400 mm) is world x = 0.
  const auto truth = test::control(sim.path("control"), {{"cmd", "truth"}});
  CHECK(truth["x_m"].get<double>() == Approx((-2.0 + 400) / 1000).margin(1e-9));
}

TEST_CASE("the carriage moves as commanded with a trapezoidal profile") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  const std::string ctl = sim.path("control");
  reset_and_sync(stand);
  send(stand, "$H");
  CHECK_THAT(send(stand, "G1 X-402 F30000"), Catch::EndsWith("ok\r\n"));  // ok on planning, not completion
  // During the move: Run, speed never above the commanded feed, position monotonic.
  double last = -2.0, top = 0;
  const auto done = poll_until(stand, [&](const g::Status& s) {
    if (s.state == "Run") {
      CHECK(s.pos[0] <= last + 1e-9);
      CHECK(s.feed <= 30000.5);
      last = s.pos[0];
      top = std::max(top, s.feed);
    }
    return s.state == "Idle";
  });
  CHECK(done.pos[0] == Approx(-402.0));
  CHECK(top > 20000);  // it did reach cruise speed
  // The world agrees: rail centre, at rest.
  const auto t = test::control(ctl, {{"cmd", "truth"}});
  CHECK(t["x_m"].get<double>() == Approx(-0.002).margin(1e-9));
  CHECK(t["vx_mps"].get<double>() == Approx(0.0).margin(1e-9));
  // G4 is a motion-done barrier: its ok comes only after the queued move ends.
  send(stand, "G1 X-100 F60000");
  send(stand, "G4 P0.01");
  CHECK(status(stand).pos[0] == Approx(-100.0));
}

TEST_CASE("feed hold decelerates to Hold:0, keeps position, and resumes on cycle start") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  reset_and_sync(stand);
  send(stand, "$H");
  const std::string settings = send(stand, "$$");
  const auto a120 = settings.find("$120=");
  REQUIRE(a120 != std::string::npos);
  const double accel = std::stod(settings.substr(a120 + 5));  // mm/s²
  send(stand, "G1 X-600 F12000");
  poll_until(stand, [](const g::Status& s) { return s.state == "Run" && s.pos[0] < -100; });
  const auto before = test::control(sim.path("control"), {{"cmd", "truth"}});
  const double v = std::abs(before["vx_mps"].get<double>()) * 1e3;  // cruising, mm/s
  REQUIRE(v == Approx(200.0));
  stand.write("!");
  bool decelerating = false;
  const auto held = poll_until(stand, [&](const g::Status& s) {
    decelerating |= s.state == "Hold" && s.substate == 1;
    return s.state == "Hold" && s.substate == 0;
  });
  CHECK(decelerating);
  // It ramps down at $120 like the firmware's planner: at least v²/2a past where it was before
  // '!' (the world's x is MPos + 400 mm: the rail centre is MPos -400, see above).
  const double travel_mm = before["x_m"].get<double>() * 1e3 - (held.pos[0] + 400.0);
  CHECK(travel_mm >= 0.98 * v * v / (2 * accel));
  CHECK(held.feed == 0);
  CHECK(status(stand).pos[0] == Approx(held.pos[0]));  // standing still
  CHECK(held.pos[0] > -600);
  stand.write("~");
  const auto end = poll_until(stand, [](const g::Status& s) { return s.state == "Idle"; });
  CHECK(end.pos[0] == Approx(-600.0));
}

TEST_CASE("jog runs, jog cancel stops it and returns to Idle") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  reset_and_sync(stand);
  send(stand, "$H");
  CHECK_THAT(send(stand, "$J=G91 X-500 F6000"), Catch::EndsWith("ok\r\n"));
  poll_until(stand, [](const g::Status& s) { return s.state == "Jog" && s.pos[0] < -20; });
  CHECK_THAT(send(stand, "G0 X-10"), Catch::Contains("error:9"));  // G-code locked during a jog
  stand.write("\x85");
  const auto st = poll_until(stand, [](const g::Status& s) { return s.state == "Idle"; });
  CHECK(st.pos[0] > -500);
  CHECK(st.pos[0] < -20);
}

TEST_CASE("a hard limit trips ALARM:1, blocks until reset and reports the pin") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  reset_and_sync(stand);
  send(stand, "$H");
  send(stand, "G1 X-700 F6000");
  REQUIRE(test::control(sim.path("control"),
                        {{"cmd", "fault"}, {"device", "stand"}, {"kind", "limit"}, {"axis", "X"}})["ok"]);
  CHECK_THAT(stand.read_line_with("ALARM:"), Catch::Contains("ALARM:1\r\n"));
  stand.write("\x18");  // before "[MSG:Reset to continue]" (0.5 s later): real Grbl discards it
  CHECK_THAT(stand.read_line_with("Reset to continue"), Catch::Contains("[MSG:Reset to continue]\r\n"));
  stand.write("?");
  CHECK(stand.read_for(std::chrono::milliseconds(300)).empty());  // critical alarm: no status, no banner
  stand.write("\x18");
  const std::string after = stand.read_line_with("unlock");
  CHECK_THAT(after, Catch::Contains("[MSG:Check Limits]"));
  const auto st = status(stand);
  CHECK(st.state == "Alarm");
  CHECK(st.pins == "X");
}

TEST_CASE("homing that never finds its switch ends in ALARM:9") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand"));
  reset_and_sync(stand);
  REQUIRE(test::control(sim.path("control"), {{"cmd", "fault"}, {"device", "stand"}, {"kind", "homing-fail"}})["ok"]);
  stand.write("$H\n");
  const std::string r = stand.read_line_with("unlock", std::chrono::milliseconds(60000));
  CHECK_THAT(r, Catch::StartsWith("ALARM:9\r\nok\r\n\r\nGrbl 1.1h"));
}
