// rig-sim start-up and shutdown contract, and determinism by --seed.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "protocols/evalkit.hpp"
#include "sim_process.hpp"

namespace ek = rig::protocols::evalkit;

namespace {
const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

std::vector<ek::BinaryRecord> records(rig::test::SimProcess& sim) {
  rig::test::SerialClient kit(sim.path("evalkit"));
  kit.write("!mode binary\n!cfg samples=330 first=250 count=64\n!start count=5\n");
  std::vector<ek::BinaryRecord> out;
  auto decode = [&](const std::string& b) {
    ek::KitStreamDecoder d;
    d.feed(b);
    out.clear();
    bool done = false;
    while (auto it = d.poll()) {
      if (auto* f = std::get_if<ek::KitStreamDecoder::Frame>(&*it)) out.push_back(f->record);
      if (auto* l = std::get_if<ek::KitStreamDecoder::Line>(&*it)) done = done || l->text.rfind("#rig done", 0) == 0;
    }
    return done;
  };
  decode(kit.read_until(decode));
  return out;
}
}  // namespace

TEST_CASE("READY lists every endpoint, ready.json matches, SIGTERM shuts down cleanly") {
  rig::test::SimProcess sim(kConfig);
  const auto& r = sim.ready();
  for (const char* k : {"stand", "evalkit", "cf_serial", "crtp_udp", "natnet", "control", "truth_log"}) {
    INFO(k);
    CHECK(r.contains(k));
  }
  CHECK(std::filesystem::is_symlink(sim.path("stand")));
  nlohmann::json file;
  std::ifstream(sim.path("run_dir") + "/ready.json") >> file;
  CHECK(file == r);
  // Control commands are logged as ground truth.
  REQUIRE(rig::test::control(sim.path("control"), {{"cmd", "temp"}, {"value", 25.0}})["ok"]);
  std::ifstream log(sim.path("truth_log"));
  std::string line;
  std::getline(log, line);
  CHECK_THAT(line, Catch::Contains("\"cmd\":\"temp\""));
  CHECK(sim.stop() == 0);
}

TEST_CASE("the same seed gives the same records, another seed does not") {
  std::vector<ek::BinaryRecord> a, b, c;
  {
    rig::test::SimProcess s(kConfig, 5);
    a = records(s);
  }
  {
    rig::test::SimProcess s(kConfig, 5);
    b = records(s);
  }
  {
    rig::test::SimProcess s(kConfig, 6);
    c = records(s);
  }
  REQUIRE(a.size() == 10);
  REQUIRE(b.size() == 10);
  REQUIRE(c.size() == 10);
  for (std::size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].iq == b[i].iq);  // the kit's timestamps follow the wall clock; the IQ does not
  }
  CHECK_FALSE(a[0].iq == c[0].iq);
}
