// RedSwallowKit against rig-sim's eval kit over the real pseudo-terminal: identity, configuration
// and its timing rules, binary and text streams into the record sink, refusals as Rejected with
// the kit's reason, garbled output counted and survived, a dropped port Disconnected.
#include <catch2/catch.hpp>

#include <boost/asio/io_context.hpp>

#include "io_harness.hpp"
#include "rig/devices/redswallow_kit.hpp"
#include "sim_process.hpp"

using namespace rig;

namespace {
const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

using Harness = rig::test::IoHarness;
}  // namespace

TEST_CASE("kit driver: identify, configure a binary window, stream records with both clocks") {
  test::SimProcess sim(kConfig);
  Harness h;
  devices::RedSwallowKit kit(h.io, sim.path("evalkit"));
  REQUIRE(h.wait([&](auto d) { kit.connect(d); }));
  REQUIRE(kit.identity().sensors.size() == 2);
  CHECK(kit.identity().sensors[1].second == 175000u);
  devices::KitSettings s;
  s.samples = 330;
  s.first = 250;
  s.count = 80;
  REQUIRE(h.wait([&](auto d) { kit.configure(s, d); }));
  CHECK(kit.timing().min_gap_us > 330 / 87.5e3 * 1e6);
  std::vector<devices::KitRecord> got;
  std::optional<uint64_t> done;
  kit.on_stream_end([&](uint64_t n) { done = n; });
  REQUIRE(h.wait([&](auto d) {
    kit.start(
        20, std::nullopt, [&](const devices::KitRecord& r) { got.push_back(r); }, d);
  }));
  h.until([&] { return done.has_value(); });
  REQUIRE(got.size() == 40);
  CHECK(*done == 40);
  CHECK(got[0].first_sample == 250);
  CHECK(got[0].record.iq.size() == 80u);
  // Kit clock: 40 ppm fast with 20 us RMS jitter per stamp (fixtures/sim.json).
  CHECK(got[1].time_us - got[0].time_us == Approx(kit.timing().min_gap_us).margin(120));
  CHECK(got[1].host_time_s >= got[0].host_time_s);
  CHECK(kit.stats().bad_frames == 0);
}

TEST_CASE("kit driver: text mode, refusals, garbage and a dropped port") {
  test::SimProcess sim(kConfig);
  Harness h;
  devices::RedSwallowKit kit(h.io, sim.path("evalkit"));
  REQUIRE(h.wait([&](auto d) { kit.connect(d); }));
  devices::KitSettings bad;
  bad.sequence = {{0, 1, 1000}, {1, 0, 1000}};
  const Status refused = h.wait([&](auto d) { kit.configure(bad, d); });
  REQUIRE_FALSE(refused);
  CHECK(refused.error().code == Errc::kRejected);
  CHECK_THAT(refused.error().message, Catch::Contains("err 6"));

  devices::KitSettings text;
  text.binary = false;
  text.samples = 330;
  REQUIRE(h.wait([&](auto d) { kit.configure(text, d); }));
  REQUIRE(test::control(sim.path("control"),
                        {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "garbage"}, {"bytes", 40}})["ok"]);
  std::vector<devices::KitRecord> got;
  std::optional<uint64_t> done;
  kit.on_stream_end([&](uint64_t n) { done = n; });
  REQUIRE(h.wait([&](auto d) {
    kit.start(
        3, 110000, [&](const devices::KitRecord& r) { got.push_back(r); }, d);
  }));
  h.until([&] { return done.has_value(); });
  CHECK(got.size() == 6);
  CHECK(kit.stats().bad_lines + kit.stats().bad_frames >= 1);
  CHECK(kit.header().sensors.size() == 2);

  REQUIRE(test::control(sim.path("control"), {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "drop"}})["ok"]);
  h.until([&] { return kit.health().level == HealthLevel::kFaulted; });
  const Status after = h.wait([&](auto d) { kit.stop(d); });
  CHECK(after.error().code == Errc::kDisconnected);
}
