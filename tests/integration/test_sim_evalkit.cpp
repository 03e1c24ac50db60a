// The simulated eval kit over its real pseudo-terminal: protocol replies, timing refusal,
// Red Swallow text and binary output, link-rate overruns, faults. Synchronised on replies.
#include <catch2/catch.hpp>

#include "protocols/evalkit.hpp"
#include "protocols/redswallow.hpp"
#include "sim_process.hpp"

using namespace rig;
namespace ek = protocols::evalkit;

namespace {

const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

std::vector<protocols::RsRecord> records_of(const std::string& text, protocols::RsHeader* header = nullptr,
                                            std::size_t* errors = nullptr) {
  protocols::RedSwallowParser p;
  p.feed(text);
  p.finish();
  std::vector<protocols::RsRecord> out;
  while (auto e = p.poll())
    if (auto* r = std::get_if<protocols::RsRecord>(&*e)) out.push_back(*r);
  if (header) *header = p.header();
  if (errors) *errors = p.stats().errors;
  return out;
}

std::string command(test::SerialClient& kit, const std::string& cmd, const std::string& expect) {
  kit.write(cmd + "\n");
  return kit.read_line_with(expect);
}

}  // namespace

TEST_CASE("eval kit answers hello, timing and status in batrig's grammar") {
  test::SimProcess sim(kConfig);
  test::SerialClient kit(sim.path("evalkit"));
  const auto hello = ek::parse_reply(command(kit, "!hello", "#rig hello"));
  REQUIRE(hello);
  const auto& h = std::get<ek::HelloReply>(*hello);
  REQUIRE(h.sensors.size() == 2);
  CHECK(h.sensors[0].first == 0);
  CHECK(h.sensors[1].second == 175000u);
  const std::string t = command(kit, "!timing", "#rig timing");
  const auto tr = std::get<ek::TimingReply>(*ek::parse_reply(t.substr(t.find("#rig timing"))));
  CHECK(tr.min_gap_us > 340 / 87.5e3 * 1e6);  // at least the record window
  CHECK(tr.link_bytes_per_s == 92160u);
  CHECK_THAT(command(kit, "!status", "#rig status"), Catch::Contains("state=idle"));
}

TEST_CASE("eval kit refuses schedules faster than physics and bad commands with an error code") {
  test::SimProcess sim(kConfig);
  test::SerialClient kit(sim.path("evalkit"));
  CHECK_THAT(command(kit, "!seq AB,BA@1000", "#rig err"), Catch::Contains("#rig err 6 slot 1 gap 1000 us < minimum"));
  CHECK_THAT(command(kit, "!start period=100", "#rig err"), Catch::Contains("#rig err 6 period 100 us"));
  CHECK_THAT(command(kit, "!fly", "#rig err"), Catch::Contains("#rig err 1 unknown command '!fly'"));
  CHECK_THAT(command(kit, "!cfg odr=3", "#rig err"), Catch::Contains("#rig err 2 odr must be 2, 4 or 8"));
  CHECK_THAT(command(kit, "!cfg first=300 count=64", "#rig err"), Catch::Contains("exceeds samples=340"));
  CHECK_THAT(command(kit, "!" + std::string(100, 'x'), "#rig err"), Catch::Contains("#rig err 7"));
  // After all that the kit still works.
  CHECK_THAT(command(kit, "!hello", "#rig hello"), Catch::Contains("proto=1"));
}

TEST_CASE("eval kit streams Red Swallow records at the scheduled rate") {
  test::SimProcess sim(kConfig);
  test::SerialClient kit(sim.path("evalkit"));
  command(kit, "!cfg samples=330", "#rig ok cfg");
  // A cycle period the 921600-baud link can carry for two full text records (~9 kB).
  const std::string out = command(kit, "!start count=10 period=110000", "#rig done");
  protocols::RsHeader hdr;
  std::size_t errors = 0;
  const auto recs = records_of(out, &hdr, &errors);
  CHECK(errors == 0);
  REQUIRE(hdr.sensors.size() == 2);
  CHECK(hdr.sensors[0].nb_samples == 330);
  REQUIRE(recs.size() == 20);
  for (std::size_t i = 0; i < recs.size(); ++i) {
    CHECK(recs[i].tx_id == static_cast<int>(i % 2));
    CHECK(recs[i].rx_id == static_cast<int>(1 - i % 2));
    CHECK(recs[i].annotation == i % 2);
    CHECK(recs[i].iq.size() == 330u);
    CHECK(recs[i].detected);
    CHECK(recs[i].range_cm == Approx(56.4).margin(1.5));  // one-way range of the 0.56 m echo path
  }
  // Trigger spacing on the kit's clock (40 ppm fast): B→A follows A→B at the minimum gap the kit
  // announced; cycles follow the requested period.
  const std::string timing = command(kit, "!timing", "#rig timing");
  const auto tr = std::get<ek::TimingReply>(*ek::parse_reply(timing.substr(timing.find("#rig timing"))));
  for (std::size_t i = 1; i < recs.size(); ++i) {
    const double want = i % 2 ? tr.min_gap_us * 1e-6 : 0.110 - tr.min_gap_us * 1e-6;
    CHECK(recs[i].time_s - recs[i - 1].time_s == Approx(want).margin(2e-4));
  }
}

TEST_CASE("binary mode with a readout window: framed, CRC-checked, first sample kept") {
  test::SimProcess sim(kConfig);
  test::SerialClient kit(sim.path("evalkit"));
  command(kit, "!mode binary", "#rig ok mode");
  command(kit, "!cfg samples=330 first=260 count=64", "#rig ok cfg");
  kit.write("!start count=25\n");
  // read_until hands over everything read so far; decode it afresh until "#rig done" shows.
  auto decode = [](const std::string& bytes, std::vector<ek::BinaryRecord>& frames, uint64_t& crc_errors) {
    ek::KitStreamDecoder dec;
    dec.feed(bytes);
    bool done = false;
    frames.clear();
    while (auto it = dec.poll()) {
      if (auto* f = std::get_if<ek::KitStreamDecoder::Frame>(&*it)) frames.push_back(f->record);
      if (auto* l = std::get_if<ek::KitStreamDecoder::Line>(&*it)) done = done || l->text.rfind("#rig done", 0) == 0;
    }
    crc_errors = dec.crc_errors();
    return done;
  };
  std::vector<ek::BinaryRecord> frames;
  uint64_t crc_errors = 0;
  const std::string bytes = kit.read_until([&](const std::string& b) { return decode(b, frames, crc_errors); });
  const bool done = decode(bytes, frames, crc_errors);
  CHECK(done);
  CHECK(crc_errors == 0);
  REQUIRE(frames.size() == 50);
  for (const auto& f : frames) {
    CHECK(f.first == 260);
    CHECK(f.iq.size() == 64u);
  }
  CHECK(frames[1].time_us > frames[0].time_us);
}

TEST_CASE("full text records outrun a 921600-baud link and are counted as overruns") {
  test::SimProcess sim(kConfig);
  test::SerialClient kit(sim.path("evalkit"));
  kit.write("!start count=200\n");
  // 400 records of about 4.5 kB at the minimum gap need ~780 kB/s; the link carries 92 kB/s.
  const std::string out = kit.read_line_with("#rig done", std::chrono::milliseconds(30000));
  const auto recs = records_of(out);
  const std::string status = command(kit, "!status", "#rig status");
  const auto st = std::get<ek::StatusReply>(*ek::parse_reply(status.substr(status.find("#rig status"))));
  CHECK(st.overruns > 0);
  CHECK(recs.size() + st.overruns >= 400);
  CHECK(recs.size() < 400);
}

TEST_CASE("eval kit faults from the control channel: garbage, no echo, stall, drop") {
  test::SimProcess sim(kConfig);
  test::SerialClient kit(sim.path("evalkit"));
  const std::string ctl = sim.path("control");
  command(kit, "!cfg samples=330", "#rig ok cfg");

  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "garbage"}, {"bytes", 50}})["ok"]);
  std::size_t errors = 0;
  records_of(command(kit, "!start count=2 period=110000", "#rig done"), nullptr, &errors);
  CHECK(errors == 1);  // the garbled line is reported; the records around it are kept

  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "no-echo"}, {"sensor", 1}})["ok"]);
  const auto recs = records_of(command(kit, "!start count=2 period=110000", "#rig done"));
  REQUIRE(recs.size() == 4);
  CHECK_FALSE(recs[0].detected);  // A→B: B hears nothing
  CHECK(recs[1].detected);
  CHECK_THAT(command(kit, "!status", "#rig status"), Catch::Contains("fault=no-echo:1"));
  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "clear"}})["ok"]);

  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "stall"}})["ok"]);
  kit.write("!status\n");
  CHECK(kit.read_for(std::chrono::milliseconds(300)).empty());
  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "unstall"}})["ok"]);
  kit.write("!status\n");
  CHECK_THAT(kit.read_line_with("#rig status"), Catch::Contains("state=idle"));

  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "drop"}})["ok"]);
  CHECK(kit.wait_hangup());
  // The link comes back behind the same name, like a replugged USB device.
  REQUIRE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "reconnect"}})["ok"]);
  auto again = std::make_unique<test::SerialClient>(sim.path("evalkit"));
  REQUIRE(again);
  CHECK_THAT(command(*again, "!hello", "#rig hello"), Catch::Contains("proto=1"));

  CHECK_FALSE(test::control(ctl, {{"cmd", "fault"}, {"device", "evalkit"}, {"kind", "melt"}})["ok"]);
  CHECK_FALSE(test::control(ctl, {{"cmd", "levitate"}})["ok"]);
}
