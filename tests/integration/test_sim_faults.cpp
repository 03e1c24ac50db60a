// The remaining control-channel faults and world changes, each observed on the device's own wire:
// stand garbage, stall and drop; kit saturation; mocap silence; Crazyflie serial drop; a manual
// height change seen by the kit; bad control requests.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>

#include "protocols/evalkit.hpp"
#include "protocols/redswallow.hpp"
#include "sim_process.hpp"

using rig::test::control;
namespace ek = rig::protocols::evalkit;

namespace {
const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

nlohmann::json fault(const rig::test::SimProcess& s, nlohmann::json f) {
  f["cmd"] = "fault";
  return control(s.path("control"), f);
}

std::vector<rig::protocols::RsRecord> kit_records(rig::test::SerialClient& kit) {
  kit.write("!cfg samples=330\n!start count=2 period=110000\n");
  const std::string out = kit.read_line_with("#rig done");
  rig::protocols::RedSwallowParser p;
  p.feed(out);
  std::vector<rig::protocols::RsRecord> r;
  while (auto e = p.poll())
    if (auto* x = std::get_if<rig::protocols::RsRecord>(&*e)) r.push_back(*x);
  return r;
}
}  // namespace

TEST_CASE("stand faults: garbage on the line, a stalled controller, a dropped and replugged port") {
  rig::test::SimProcess sim(kConfig);
  rig::test::SerialClient stand(sim.path("stand"));
  stand.write("?");
  stand.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  REQUIRE(fault(sim, {{"device", "stand"}, {"kind", "garbage"}, {"bytes", 20}})["ok"]);
  const std::string g = stand.read_until([](const std::string& b) { return b.size() >= 22; });
  CHECK(g.size() == 22);  // 20 bytes and a line end a driver must reject
  REQUIRE(fault(sim, {{"device", "stand"}, {"kind", "stall"}})["ok"]);
  stand.write("?");
  CHECK(stand.read_for(std::chrono::milliseconds(300)).empty());
  REQUIRE(fault(sim, {{"device", "stand"}, {"kind", "unstall"}})["ok"]);
  stand.write("?");
  CHECK_THAT(stand.read_line_with(">"), Catch::Contains("<Alarm|"));
  REQUIRE(fault(sim, {{"device", "stand"}, {"kind", "drop"}})["ok"]);
  CHECK(stand.wait_hangup());
  REQUIRE(fault(sim, {{"device", "stand"}, {"kind", "reconnect"}})["ok"]);
  rig::test::SerialClient again(sim.path("stand"));
  again.write("$I\n");
  CHECK_THAT(again.read_line_with("ok"), Catch::Contains("[VER:1.1h.20190830:]"));
}

TEST_CASE("kit saturation and a manual height change are seen in the records") {
  rig::test::SimProcess sim(kConfig);
  rig::test::SerialClient kit(sim.path("evalkit"));
  const auto base = kit_records(kit);
  REQUIRE(base.size() == 4);
  REQUIRE(fault(sim, {{"device", "evalkit"}, {"kind", "saturate"}, {"sensor", 0}})["ok"]);
  const auto sat = kit_records(kit);
  REQUIRE(sat.size() == 4);
  const auto& q = sat[1].iq[200];  // B→A: A clips everything at full scale
  CHECK(std::hypot(q.i, q.q) == Approx(25000).margin(2));
  REQUIRE(fault(sim, {{"device", "evalkit"}, {"kind", "clear"}})["ok"]);
  REQUIRE(control(sim.path("control"), {{"cmd", "height"}, {"value", 0.40}})["ok"]);
  const auto lower = kit_records(kit);
  REQUIRE(lower.size() == 4);
  CHECK(base[0].range_cm == Approx(56.5).margin(1.5));
  CHECK(lower[0].range_cm == Approx(40.5).margin(1.5));
  CHECK_FALSE(control(sim.path("control"), {{"cmd", "height"}, {"value", -1}})["ok"]);
  CHECK_FALSE(control(sim.path("control"), {{"cmd", "surface"}, {"name", "lava"}})["ok"]);
  CHECK_FALSE(control(sim.path("control"), {{"cmd", "height"}})["ok"]);
  // Counts and sensor ids are whole numbers in range, refused by name otherwise (not cast).
  for (const nlohmann::json& bad : {nlohmann::json{{"device", "evalkit"}, {"kind", "no-echo"}, {"sensor", 1e300}},
                                    nlohmann::json{{"device", "evalkit"}, {"kind", "drift"}, {"sensor", 0.5}},
                                    nlohmann::json{{"device", "stand"}, {"kind", "garbage"}, {"bytes", -4}},
                                    nlohmann::json{{"device", "crazyflie"}, {"kind", "link-loss"}, {"ms", 1e12}}}) {
    const auto r = fault(sim, bad);
    INFO(bad.dump() << " -> " << r.dump());
    CHECK_FALSE(r["ok"].get<bool>());
    CHECK_THAT(r.value("error", ""), Catch::Contains("must be a whole number"));
  }
}

TEST_CASE("mocap goes silent and resumes, the Crazyflie serial link drops") {
  rig::test::SimProcess sim(kConfig);
  const std::string hp = sim.path("natnet");
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<uint16_t>(std::stoi(hp.substr(hp.find(':') + 1))));
  ::sendto(fd, "\0\0\0\0", 4, 0, reinterpret_cast<sockaddr*>(&a), sizeof a);
  auto frame_within = [&](int ms) {
    char buf[2048];
    for (int w = 0; w < ms; w += 20) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 20) > 0 && ::recv(fd, buf, sizeof buf, 0) > 100 && buf[0] == 7) return true;
    }
    return false;
  };
  CHECK(frame_within(1000));
  REQUIRE(fault(sim, {{"device", "natnet"}, {"kind", "silent"}})["ok"]);
  char drain[2048];
  while (::recv(fd, drain, sizeof drain, MSG_DONTWAIT) > 0) {
  }
  CHECK_FALSE(frame_within(300));
  REQUIRE(fault(sim, {{"device", "natnet"}, {"kind", "resume"}})["ok"]);
  CHECK(frame_within(1000));
  ::close(fd);

  rig::test::SerialClient cf(sim.path("cf_serial"));
  REQUIRE(fault(sim, {{"device", "crazyflie"}, {"kind", "drop"}})["ok"]);
  CHECK(cf.wait_hangup());
}
