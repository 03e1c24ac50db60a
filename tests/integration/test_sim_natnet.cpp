// Simulated Motive over real UDP, checked with an independent NatNet 3.1 decoder written here
// from the published layout (not protocols/natnet.hpp): server info, model definitions, frames,
// the mocap following the carriage, dropouts, requests.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>

#include "sim_process.hpp"

namespace {

const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

class Udp {
 public:
  explicit Udp(uint16_t port) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    to_ = a;
    to_.sin_port = htons(port);
  }
  ~Udp() { ::close(fd_); }
  void send(uint16_t id, const std::string& payload) {
    std::string d(4, '\0');
    const uint16_t n = static_cast<uint16_t>(payload.size());
    std::memcpy(d.data(), &id, 2);
    std::memcpy(d.data() + 2, &n, 2);
    d += payload;
    ::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&to_), sizeof to_);
  }
  /// Next datagram with message id `id` (others are skipped), within the deadline.
  std::string recv(uint16_t id, int deadline_ms = 3000) {
    char buf[65536];
    for (int waited = 0; waited < deadline_ms;) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) {
        waited += 100;
        continue;
      }
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n >= 4 && static_cast<uint8_t>(buf[0]) + 256 * static_cast<uint8_t>(buf[1]) == id)
        return std::string(buf, static_cast<std::size_t>(n));
    }
    return {};
  }

 private:
  int fd_;
  sockaddr_in to_;
};

template <class T>
T at(const std::string& d, std::size_t off) {
  T v{};
  REQUIRE(off + sizeof(T) <= d.size());
  std::memcpy(&v, d.data() + off, sizeof(T));
  return v;
}

// Independent 3.1 frame decoder for frames with no marker sets, no unlabelled markers, rigid
// bodies only: returns frame number, body id, position, tracking flag, timestamp.
struct Decoded {
  int32_t frame;
  int32_t id;
  float x, y, z;
  bool tracked;
  double timestamp;
  uint64_t mid_exposure;
};
Decoded decode(const std::string& d) {
  REQUIRE(at<uint16_t>(d, 2) == d.size() - 4);  // exact payload size
  std::size_t o = 4;
  Decoded r{};
  r.frame = at<int32_t>(d, o);
  REQUIRE(at<int32_t>(d, o + 4) == 0);   // marker sets
  REQUIRE(at<int32_t>(d, o + 8) == 0);   // unlabelled markers
  REQUIRE(at<int32_t>(d, o + 12) == 1);  // one rigid body
  o += 16;
  r.id = at<int32_t>(d, o);
  r.x = at<float>(d, o + 4);
  r.y = at<float>(d, o + 8);
  r.z = at<float>(d, o + 12);
  r.tracked = (at<int16_t>(d, o + 36) & 1) != 0;
  o += 38 + 16;  // rigid body, then skeletons, labelled markers, force plates, devices = 0
  o += 8;        // timecode, timecode sub
  r.timestamp = at<double>(d, o);
  r.mid_exposure = at<uint64_t>(d, o + 8);
  o += 8 + 24 + 2;
  REQUIRE(at<int32_t>(d, o) == 0);  // end-of-data tag
  REQUIRE(o + 4 == d.size());
  return r;
}

uint16_t port_of(const rig::test::SimProcess& sim) {
  const std::string s = sim.path("natnet");
  return static_cast<uint16_t>(std::stoi(s.substr(s.find(':') + 1)));
}

std::string connect_payload() {
  std::string p(271, '\0');  // SDK 4.1 PythonClient form: "Ping" name, bitstream request 4.1
  std::memcpy(p.data(), "Ping", 4);
  p[265] = 4;
  p[266] = 1;
  return p;
}

}  // namespace

TEST_CASE("Motive simulator answers connect with a 3.1 server info and model definitions") {
  rig::test::SimProcess sim(kConfig);
  Udp c(port_of(sim));
  c.send(0, connect_payload());
  const std::string si = c.recv(1);
  REQUIRE(si.size() == 283);
  CHECK(std::string(si.data() + 4) == "Motive");
  CHECK(static_cast<int>(si[4 + 260]) == 3);
  CHECK(static_cast<int>(si[4 + 261]) == 1);
  CHECK(at<uint64_t>(si, 4 + 264) == 1000000000u);
  CHECK(at<uint16_t>(si, 4 + 272) == sim.ready()["natnet_data_port"].get<uint16_t>());
  c.send(4, std::string(1, '\0'));
  const std::string md = c.recv(5);
  REQUIRE(md.size() > 12);
  CHECK(at<int32_t>(md, 4) == 1);  // one dataset
  CHECK(at<int32_t>(md, 8) == 1);  // a rigid body
  CHECK(std::string(md.data() + 12) == "batdeck");
  c.send(2, std::string("FrameRate\0", 10));
  const std::string fr = c.recv(3);
  REQUIRE(fr.size() == 8);
  CHECK(at<float>(fr, 4) == 120.0f);
  c.send(2, std::string("Bogus\0", 6));
  CHECK_FALSE(c.recv(100).empty());  // NAT_UNRECOGNIZED_REQUEST
}

TEST_CASE("frames stream at the configured rate and follow the carriage") {
  rig::test::SimProcess sim(kConfig);
  Udp c(port_of(sim));
  c.send(0, connect_payload());
  REQUIRE_FALSE(c.recv(1).empty());
  Decoded prev = decode(c.recv(7));
  for (int i = 0; i < 30; ++i) {
    const Decoded f = decode(c.recv(7));
    CHECK(f.id == 1);
    CHECK(f.frame == prev.frame + 1);
    CHECK(f.timestamp - prev.timestamp == Approx(1.0 / 120));
    CHECK(f.mid_exposure > prev.mid_exposure);
    prev = f;
  }
  // Y up: the marker sits 3 cm above the CoM, 1.5 cm above the sensors at 0.56 m.
  CHECK(prev.y == Approx(0.56 + 0.015 + 0.03).margin(0.003));
  const auto before = rig::test::control(sim.path("control"), {{"cmd", "truth"}});
  CHECK(prev.x == Approx(before["x_m"].get<double>()).margin(0.002));

  // Move the carriage 200 mm toward -x and check that mocap follows.
  rig::test::SerialClient stand(sim.path("stand"));
  stand.write("?");
  stand.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  stand.write("$X\nG1 X-200 F12000\nG4 P0.01\n");
  stand.read_until([](const std::string& b) {
    std::size_t n = 0;
    for (std::size_t p = b.find("ok"); p != std::string::npos; p = b.find("ok", p + 1)) ++n;
    return n >= 3;
  });
  // Frames queued during the move are still in the socket: read on to one exposed after it ended
  // (the frame timestamp counts from the server's start, like the simulation clock).
  const auto done = rig::test::control(sim.path("control"), {{"cmd", "truth"}});
  Decoded after{};
  for (int i = 0; i < 2000; ++i) {
    after = decode(c.recv(7));
    if (after.timestamp > done["t"].get<double>()) break;
  }
  CHECK(after.x - prev.x == Approx(-0.200).margin(0.002));
  CHECK(after.x == Approx(done["x_m"].get<double>()).margin(0.002));
}

TEST_CASE("a dropout burst marks frames untracked and tracking comes back") {
  rig::test::SimProcess sim(kConfig);
  Udp c(port_of(sim));
  c.send(0, connect_payload());
  REQUIRE_FALSE(c.recv(1).empty());
  REQUIRE(rig::test::control(sim.path("control"),
                             {{"cmd", "fault"}, {"device", "natnet"}, {"kind", "dropout"}, {"ms", 200}})["ok"]);
  int untracked = 0, tracked_after = 0;
  for (int i = 0; i < 60; ++i) {
    const Decoded f = decode(c.recv(7));
    if (!f.tracked) ++untracked;
    if (untracked > 0 && f.tracked) ++tracked_after;
  }
  CHECK(untracked >= 20);  // 200 ms at 120 Hz
  CHECK(tracked_after > 0);
}
