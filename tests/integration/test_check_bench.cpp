// rigd --check-bench: the simulated bench passes every check; a bench file that names rig-sim's
// devices the way a real bench names real ones (simulated: false, device paths and addresses)
// passes too, which is the promise that a real bench differs only in its bench file; and with
// each device missing or wrong the table fails that line, names the fix, checks the others and
// exits 1.
#include <catch2/catch.hpp>

#include <fstream>
#include <functional>
#include <sstream>

#include <unistd.h>

#include "child_process.hpp"
#include "protocols/json_fields.hpp"
#include "sim_process.hpp"

namespace {

const std::string kSrc = RIG_SOURCE_DIR;

struct Checked {
  int code = -1;
  std::string text;
};

Checked check(const std::string& bench) {
  rig::test::ChildProcess p({RIG_BIN_DIR "/rigd", "--check-bench", bench});
  Checked c;
  c.code = p.wait(120);
  c.text = p.text();
  return c;
}

// A bench file that reaches rig-sim's devices by path and address, as a real bench does.
nlohmann::json real_style(const rig::test::SimProcess& sim) {
  auto b = rig::protocols::read_json_file(kSrc + "/fixtures/bench-sim.json");
  b["id"] = "sim-as-real";
  b["simulated"] = false;
  b.erase("sim_config");
  b["database"] = "/nonexistent/never-opened.sqlite";  // a check opens no database
  b["stand"]["port"] = sim.path("stand");
  b["evalkit"]["port"] = sim.path("evalkit");
  b["mocap"]["address"] = sim.path("natnet");
  b["crazyflie"]["link"] = "radio://0/80/2M/E7E7E7E7E7";
  b["crazyflie"]["simulated_dongle"] = sim.path("crazyradio");
  return b;
}

std::string write(const nlohmann::json& b) {
  char dir[] = "/tmp/check-bench-XXXXXX";
  REQUIRE(::mkdtemp(dir));
  const std::string path = std::string(dir) + "/bench.json";
  std::ofstream(path) << b.dump(2);
  return path;
}

// The table's line for a check: "PASS  device  check  result" (and its fix line when failed).
std::string line_of(const std::string& text, const std::string& device, const std::string& check_name) {
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l)) {
    if (l.size() > 17 && l.find(device) == 6 && l.compare(17, check_name.size(), check_name) == 0) return l;
  }
  return "";
}

}  // namespace

TEST_CASE("rigd --check-bench passes the simulated bench and its radio twin") {
  for (const char* bench : {"bench-sim.json", "bench-sim-radio.json"}) {
    INFO(bench);
    const auto c = check(kSrc + "/fixtures/" + bench);
    INFO(c.text);
    CHECK(c.code == 0);
    CHECK_THAT(c.text, Catch::Contains("checks passed"));
    CHECK_THAT(line_of(c.text, "stand", "settings"), Catch::StartsWith("PASS"));
    CHECK_THAT(line_of(c.text, "evalkit", "port and !hello"), Catch::Contains("batrig-kit-"));
    CHECK_THAT(line_of(c.text, "crazyflie", "Flow deck"), Catch::Contains("deck.bcFlow2 = 1"));
  }
}

TEST_CASE("a bench file naming rig-sim's devices as real ones passes, and each wrong device fails its line") {
  rig::test::SimProcess sim(kSrc + "/fixtures/sim.json");
  const auto good = real_style(sim);
  {
    const auto c = check(write(good));
    INFO(c.text);
    CHECK(c.code == 0);
    CHECK_THAT(line_of(c.text, "crazyflie", "radio link quality"), Catch::StartsWith("PASS"));
  }
  struct Case {
    const char* what;
    std::function<void(nlohmann::json&)> edit;
    const char* device;
    const char* check;
    const char* result;  ///< in the failed line
    const char* fix;     ///< in the fix line
  };
  const std::vector<Case> cases = {
      {"stand missing", [](auto& b) { b["stand"]["port"] = "/dev/nonexistent-stand"; }, "stand", "port and Grbl banner",
       "/dev/nonexistent-stand", "is the stand plugged in"},
      {"stand settings differ", [](auto& b) { b["stand"]["grbl_settings"]["$100"] = 81; }, "stand", "settings", "$100",
       "write_settings"},
      {"kit missing", [](auto& b) { b["evalkit"]["port"] = "/dev/nonexistent-kit"; }, "evalkit", "port and !hello",
       "/dev/nonexistent-kit", "kit firmware flashed"},
      {"kit sensor not there", [](auto& b) { b["evalkit"]["sensor_b"] = 3; }, "evalkit", "sensors",
       "sensor_b D not both reported", "sensor_a / sensor_b"},
      {"mocap rigid body wrong", [](auto& b) { b["mocap"]["rigid_body_id"] = 7; }, "mocap", "rigid body 7",
       "no rigid body with id 7", "Streaming ID"},
      {"mocap missing", [](auto& b) { b["mocap"]["address"] = "127.0.0.1:9"; }, "mocap", "NatNet server",
       "no server info", "Motive running"},
      {"crazyflie on another channel", [](auto& b) { b["crazyflie"]["link"] = "radio://0/81/2M/E7E7E7E7E7"; },
       "crazyflie", "link and protocol", "no reply", "cfclient"},
  };
  for (const auto& k : cases) {
    INFO(k.what);
    auto b = good;
    k.edit(b);
    const auto c = check(write(b));
    INFO(c.text);
    CHECK(c.code == 1);
    const std::string failed = line_of(c.text, k.device, k.check);
    CHECK_THAT(failed, Catch::StartsWith("FAIL") && Catch::Contains(k.result));
    const auto at = c.text.find(failed);
    CHECK_THAT(c.text.substr(at, c.text.find("\n", c.text.find("\n", at) + 1) - at), Catch::Contains(k.fix));
    // The other devices were still checked.
    CHECK_THAT(c.text, Catch::Contains("1 of "));
  }
}
