// Simulated Motive over real UDP, checked with an independent NatNet 4.1 decoder written here
// from the published layout (not protocols/natnet.hpp): server info, model definitions (rigid
// body, marker sets), frames (rigid body, marker sets, labelled markers), the mocap following the
// carriage, dropouts, requests; and the two unicast client conventions side by side: the SDK's
// (frames to the connect's source, kept by keep-alives, dropped without them) and
// libmotioncapture's (a DataPort listener that never sends a keep-alive), past the client expiry.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>

#include "le_bytes.hpp"
#include "sim_process.hpp"

namespace {

const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

struct Datagram {
  std::string bytes;
  uint16_t from_port = 0;
  uint16_t id() const {
    return static_cast<uint16_t>(static_cast<uint8_t>(bytes[0]) + 256 * static_cast<uint8_t>(bytes[1]));
  }
};

class Udp {
 public:
  /// A socket on 127.0.0.1:<ephemeral> (the SDK samples' and rigd's), talking to the sim's
  /// command port.
  explicit Udp(uint16_t server_port) : Udp(server_port, INADDR_LOOPBACK, 0, false) {}
  /// libmotioncapture's data socket: 0.0.0.0:<port> with SO_REUSEADDR.
  static Udp listener(uint16_t server_port, uint16_t port) { return Udp(server_port, INADDR_ANY, port, true); }
  Udp(Udp&& o) noexcept : fd_(std::exchange(o.fd_, -1)), bound_(o.bound_), to_(o.to_) {}
  ~Udp() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool bound() const { return bound_; }
  int fd() const { return fd_; }
  void send(uint16_t id, const std::string& payload = {}) {
    std::string d(4, '\0');
    const uint16_t n = static_cast<uint16_t>(payload.size());
    std::memcpy(d.data(), &id, 2);
    std::memcpy(d.data() + 2, &n, 2);
    d += payload;
    ::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&to_), sizeof to_);
  }
  /// The next datagram, if one arrives within the deadline (a failure bound, not a measurement).
  std::optional<Datagram> next(int deadline_ms = 3000) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, deadline_ms) <= 0) return std::nullopt;
    return take();
  }
  /// A datagram already queued, without waiting.
  std::optional<Datagram> take() {
    char buf[65536];
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t n = ::recvfrom(fd_, buf, sizeof buf, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &len);
    if (n < 4) return std::nullopt;
    return Datagram{std::string(buf, static_cast<std::size_t>(n)), ntohs(from.sin_port)};
  }
  /// The next datagram with message id `id` (others are skipped), within the deadline.
  std::string recv(uint16_t id, int deadline_ms = 3000) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(deadline_ms);
    while (std::chrono::steady_clock::now() < until) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now());
      const auto d = next(static_cast<int>(left.count()) + 1);
      if (d && d->id() == id) return d->bytes;
    }
    return {};
  }

 private:
  Udp(uint16_t server_port, uint32_t addr, uint16_t port, bool reuse) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    const int one = 1;
    if (reuse) ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(addr);
    a.sin_port = htons(port);
    bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    to_.sin_family = AF_INET;
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    to_.sin_port = htons(server_port);
  }
  int fd_ = -1;
  bool bound_ = false;
  sockaddr_in to_{};
};

using rig::test::le_at;
std::string cstr(const std::string& d, std::size_t& o) {
  const auto e = d.find('\0', o);
  REQUIRE(e != std::string::npos);
  std::string s = d.substr(o, e - o);
  o = e + 1;
  return s;
}
std::array<float, 3> xyz(const std::string& d, std::size_t o) {
  return {le_at<float>(d, o), le_at<float>(d, o + 4), le_at<float>(d, o + 8)};
}

// Independent 4.1 frame decoder for what the sim streams: marker sets, no other markers, one
// rigid body, labelled markers, every other section empty; each section's byte count checked.
struct Labelled {
  int32_t id;
  std::array<float, 3> pos;
  float size;
  int16_t params;
  float residual;
};
struct Decoded {
  int32_t frame;
  std::vector<std::pair<std::string, std::vector<std::array<float, 3>>>> sets;
  int32_t id;
  float x, y, z;
  bool tracked;
  std::vector<Labelled> labelled;
  double timestamp;
  uint64_t mid_exposure;
};
Decoded decode(const std::string& d) {
  REQUIRE(d.size() >= 4);
  REQUIRE(le_at<uint16_t>(d, 0) == 7);
  REQUIRE(le_at<uint16_t>(d, 2) == d.size() - 4);  // exact payload size
  std::size_t o = 4;
  Decoded r{};
  r.frame = le_at<int32_t>(d, o);
  o += 4;
  std::size_t end = 0;
  auto section = [&](int32_t& count) {
    count = le_at<int32_t>(d, o);
    end = o + 8 + static_cast<std::size_t>(le_at<int32_t>(d, o + 4));
    o += 8;
  };
  int32_t n = 0;
  section(n);  // marker sets
  for (int32_t i = 0; i < n; ++i) {
    std::string name = cstr(d, o);
    const int32_t k = le_at<int32_t>(d, o);
    o += 4;
    std::vector<std::array<float, 3>> ms;
    for (int32_t j = 0; j < k; ++j, o += 12) ms.push_back(xyz(d, o));
    r.sets.emplace_back(std::move(name), std::move(ms));
  }
  REQUIRE(o == end);
  section(n);  // other markers
  REQUIRE(n == 0);
  REQUIRE(o == end);
  section(n);  // rigid bodies
  REQUIRE(n == 1);
  r.id = le_at<int32_t>(d, o);
  r.x = le_at<float>(d, o + 4);
  r.y = le_at<float>(d, o + 8);
  r.z = le_at<float>(d, o + 12);
  r.tracked = (le_at<int16_t>(d, o + 36) & 1) != 0;
  o += 38;
  REQUIRE(o == end);
  for (const char* empty : {"skeletons", "assets"}) {
    INFO(empty);
    section(n);
    REQUIRE(n == 0);
    REQUIRE(o == end);
  }
  section(n);  // labelled markers, 26 bytes each
  for (int32_t i = 0; i < n; ++i, o += 26)
    r.labelled.push_back({le_at<int32_t>(d, o), xyz(d, o + 4), le_at<float>(d, o + 16), le_at<int16_t>(d, o + 20),
                          le_at<float>(d, o + 22)});
  REQUIRE(o == end);
  for (const char* empty : {"force plates", "devices"}) {
    INFO(empty);
    section(n);
    REQUIRE(n == 0);
    REQUIRE(o == end);
  }
  o += 8;  // timecode, timecode sub
  r.timestamp = le_at<double>(d, o);
  r.mid_exposure = le_at<uint64_t>(d, o + 8);
  o += 8 + 24 + 8 + 2;                 // timestamp, three tick stamps, precision timestamp, params
  REQUIRE(le_at<int32_t>(d, o) == 0);  // end-of-data tag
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

// fixtures/sim.json with natnet.client_timeout_s changed, in a directory of its own.
std::string config_with_timeout(double seconds) {
  nlohmann::json j;
  std::ifstream(kConfig) >> j;
  j["natnet"]["client_timeout_s"] = seconds;
  j["world"]["surfaces_dir"] = std::string(RIG_SOURCE_DIR) + "/fixtures/surfaces";
  char tmpl[] = "/tmp/natnet-test.XXXXXX";
  REQUIRE(::mkdtemp(tmpl));
  const std::string path = std::string(tmpl) + "/sim.json";
  std::ofstream(path) << j.dump(2);
  return path;
}

}  // namespace

TEST_CASE("Motive simulator answers connect with a Motive 3.1 / NatNet 4.1 server info and model definitions") {
  rig::test::SimProcess sim(kConfig);
  Udp c(port_of(sim));
  c.send(0, connect_payload());
  const auto si = c.next();
  REQUIRE(si);
  REQUIRE(si->id() == 1);
  REQUIRE(si->bytes.size() == 283);
  CHECK(si->from_port == port_of(sim));
  const std::string& s = si->bytes;
  CHECK(std::string(s.data() + 4) == "Motive");
  CHECK(std::vector<int>(s.begin() + 4 + 256, s.begin() + 4 + 264) == std::vector<int>{3, 1, 0, 0, 4, 1, 0, 0});
  CHECK(le_at<uint64_t>(s, 4 + 264) == 1000000000u);
  CHECK(le_at<uint16_t>(s, 4 + 272) == sim.ready()["natnet_data_port"].get<uint16_t>());
  CHECK(s[4 + 274] == 0);  // unicast

  c.send(4, std::string(1, '\0'));
  const std::string md = c.recv(5);
  REQUIRE(md.size() > 12);
  REQUIRE(le_at<uint16_t>(md, 2) == md.size() - 4);
  std::size_t o = 4;
  CHECK(le_at<int32_t>(md, o) == 3);  // the rigid body, its marker set, "all"
  o += 4;
  // Rigid body (4.1): type, size, name, id, parent, offset, markers, labels, marker names.
  CHECK(le_at<int32_t>(md, o) == 1);
  std::size_t end = o + 8 + static_cast<std::size_t>(le_at<int32_t>(md, o + 4));
  o += 8;
  CHECK(cstr(md, o) == "batdeck");
  CHECK(le_at<int32_t>(md, o) == 1);
  CHECK(le_at<int32_t>(md, o + 4) == -1);
  CHECK(xyz(md, o + 8) == std::array<float, 3>{0, 0, 0});  // libmotioncapture adds it to positions
  REQUIRE(le_at<int32_t>(md, o + 20) == 4);
  o += 24;
  // fixtures/sim.json markers_m, body frame (x fwd, y left, z up) → Motive (X, Y = z, Z = −y).
  CHECK(xyz(md, o) == std::array<float, 3>{0.045f, 0, 0});
  CHECK(xyz(md, o + 12) == std::array<float, 3>{-0.035f, 0, -0.035f});
  CHECK(xyz(md, o + 36) == std::array<float, 3>{0, 0.015f, -0.025f});
  o += 48;
  for (int i = 0; i < 4; ++i, o += 4) CHECK(le_at<int32_t>(md, o) == 0);  // passive markers
  for (int i = 1; i <= 4; ++i) CHECK(cstr(md, o) == "Marker" + std::to_string(i));
  CHECK(o == end);
  for (const std::string set : {"batdeck", "all"}) {
    CHECK(le_at<int32_t>(md, o) == 0);  // marker set
    end = o + 8 + static_cast<std::size_t>(le_at<int32_t>(md, o + 4));
    o += 8;
    CHECK(cstr(md, o) == set);
    REQUIRE(le_at<int32_t>(md, o) == 4);
    o += 4;
    for (int i = 1; i <= 4; ++i) CHECK(cstr(md, o) == (set == "all" ? "batdeck_" : "Marker") + std::to_string(i));
    CHECK(o == end);
  }
  CHECK(o == md.size());

  c.send(2, std::string("FrameRate\0", 10));
  const std::string fr = c.recv(3);
  REQUIRE(fr.size() == 8);
  CHECK(le_at<float>(fr, 4) == 120.0f);
  c.send(2, std::string("Bogus\0", 6));
  CHECK_FALSE(c.recv(100).empty());  // NAT_UNRECOGNIZED_REQUEST

  // NAT_REQUEST_FRAMEOFDATA is answered from the command port (libNatNet's RequestFrame), the
  // stream comes from another port (libNatNet hands only those to the frame callback).
  c.send(6);
  bool polled = false, streamed = false;
  while (!polled || !streamed) {
    const auto d = c.next();
    REQUIRE(d);
    REQUIRE(d->id() == 7);  // a poll just after the start waits for the first frame
    decode(d->bytes);
    (d->from_port == port_of(sim) ? polled : streamed) = true;
  }
}

TEST_CASE("frames stream at the configured rate with the body's markers and follow the carriage") {
  rig::test::SimProcess sim(kConfig);
  Udp c(port_of(sim));
  c.send(0, connect_payload());
  REQUIRE_FALSE(c.recv(1).empty());
  c.send(4);
  REQUIRE_FALSE(c.recv(5).empty());
  Decoded prev = decode(c.recv(7));
  for (int i = 0; i < 30; ++i) {
    const Decoded f = decode(c.recv(7));
    CHECK(f.id == 1);
    CHECK(f.frame == prev.frame + 1);
    CHECK(f.timestamp - prev.timestamp == Approx(1.0 / 120));
    CHECK(f.mid_exposure > prev.mid_exposure);
    prev = f;
  }
  // Y up: the pivot sits 3 cm above the CoM, 1.5 cm above the sensors at 0.56 m.
  CHECK(prev.y == Approx(0.56 + 0.015 + 0.03).margin(0.003));
  const auto before = rig::test::control(sim.path("control"), {{"cmd", "truth"}});
  CHECK(prev.x == Approx(before["x_m"].get<double>()).margin(0.002));

  // The markers, level at rest: pivot + the body-frame offset in Motive axes. The "batdeck" set,
  // the "all" set and the labelled markers (id = body id << 16 | 1-based index) agree.
  REQUIRE(prev.tracked);
  const std::array<std::array<float, 3>, 4> offset{
      {{0.045f, 0, 0}, {-0.035f, 0, -0.035f}, {-0.035f, 0, 0.035f}, {0, 0.015f, -0.025f}}};
  REQUIRE(prev.sets.size() == 2);
  CHECK(prev.sets[0].first == "batdeck");
  CHECK(prev.sets[1].first == "all");
  CHECK(prev.sets[1].second == prev.sets[0].second);
  REQUIRE(prev.sets[0].second.size() == 4);
  REQUIRE(prev.labelled.size() == 4);
  for (std::size_t i = 0; i < 4; ++i) {
    const Labelled& m = prev.labelled[i];
    CHECK(m.id == (1 << 16 | static_cast<int32_t>(i + 1)));
    CHECK(m.pos == prev.sets[0].second[i]);
    CHECK(m.pos[0] == Approx(prev.x + offset[i][0]).margin(0.002));
    CHECK(m.pos[1] == Approx(prev.y + offset[i][1]).margin(0.002));
    CHECK(m.pos[2] == Approx(prev.z + offset[i][2]).margin(0.002));
    CHECK(m.size == 0.0095f);
    CHECK(m.params == 0x0A);  // point-cloud solved, has model
    CHECK(m.residual > 0.0f);
  }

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
  // (the frame timestamp counts from the server's start, like the simulation clock). The client
  // keeps its subscription with a keep-alive per 100 frames.
  const auto done = rig::test::control(sim.path("control"), {{"cmd", "truth"}});
  Decoded after{};
  for (int i = 0; i < 2000; ++i) {
    if (i % 100 == 0) c.send(10);
    after = decode(c.recv(7));
    if (after.timestamp > done["t"].get<double>()) break;
  }
  CHECK(after.x - prev.x == Approx(-0.200).margin(0.002));
  CHECK(after.x == Approx(done["x_m"].get<double>()).margin(0.002));
}

TEST_CASE("a dropout burst marks frames untracked without labelled markers and tracking comes back") {
  rig::test::SimProcess sim(kConfig);
  Udp c(port_of(sim));
  c.send(0, connect_payload());
  REQUIRE_FALSE(c.recv(1).empty());
  c.send(4);
  REQUIRE_FALSE(c.recv(5).empty());
  REQUIRE(rig::test::control(sim.path("control"),
                             {{"cmd", "fault"}, {"device", "natnet"}, {"kind", "dropout"}, {"ms", 200}})["ok"]);
  int untracked = 0, tracked_after = 0;
  for (int i = 0; i < 60; ++i) {
    const Decoded f = decode(c.recv(7));
    if (!f.tracked) {
      ++untracked;
      CHECK(f.labelled.empty());
      REQUIRE(f.sets.size() == 2);
      CHECK(f.sets[0].second == std::vector<std::array<float, 3>>(4, {0, 0, 0}));  // sizes kept, not seen
    }
    if (untracked > 0 && f.tracked) ++tracked_after;
  }
  CHECK(untracked >= 20);  // 200 ms at 120 Hz
  CHECK(tracked_after > 0);
}

TEST_CASE(
    "a libmotioncapture client (a DataPort listener without keep-alives) and SDK clients are served side by "
    "side past the client expiry") {
  constexpr double kTimeoutS = 1.0, kRateHz = 120;  // the config's client_timeout_s, fixtures' rate_hz
  rig::test::SimProcess sim(config_with_timeout(kTimeoutS));
  const uint16_t cmd_port = port_of(sim);

  // libmotioncapture (src/optitrack.cpp): an ephemeral command socket sends a 4-byte NAT_CONNECT,
  // takes the next datagram as the server info and, after NAT_REQUEST_MODELDEF, the next one as
  // the model definitions; it closes that socket and listens on 0.0.0.0:<DataPort> with
  // SO_REUSEADDR. It never sends anything again.
  uint16_t data_port = 0;
  {
    Udp cmd(cmd_port);
    cmd.send(0);
    const auto si = cmd.next();
    REQUIRE(si);
    REQUIRE(si->id() == 1);
    data_port = le_at<uint16_t>(si->bytes, 4 + 272);
    CHECK(data_port == sim.ready()["natnet_data_port"].get<uint16_t>());
    cmd.send(4);
    const auto md = cmd.next();
    REQUIRE(md);
    CHECK(md->id() == 5);  // not a frame: the stream to this socket waits for this reply
  }
  Udp lmc = Udp::listener(cmd_port, data_port);
  REQUIRE(lmc.bound());  // the sim holds no bind on the DataPort

  // SDK clients (PacketClient, PythonClient, libNatNet, rigd): frames arrive on the socket the
  // connect came from. One sends a keep-alive per 12 frames (~0.1 s); one never does.
  Udp kept(cmd_port), silent(cmd_port);
  for (Udp* u : {&kept, &silent}) {
    u->send(0, connect_payload());
    REQUIRE_FALSE(u->recv(1).empty());
    u->send(4);
  }

  // Run until the silent client has been dropped (NAT_DISCONNECTBYTIMEOUT) and the DataPort
  // listener has then gone on for more than another full expiry: by then it has been silent for
  // over twice the timeout.
  std::vector<int32_t> lmc_frames, kept_frames;
  int32_t silent_last = -1, silent_after_expiry = 0;
  bool expired = false;
  int kept_count = 0;
  const auto more = [&] {
    return !expired || lmc_frames.empty() || lmc_frames.back() < silent_last + 2 * kRateHz * kTimeoutS;
  };
  while (more()) {
    pollfd p[3] = {{lmc.fd(), POLLIN, 0}, {kept.fd(), POLLIN, 0}, {silent.fd(), POLLIN, 0}};
    REQUIRE(::poll(p, 3, 3000) > 0);  // a failure bound: frames come every 8 ms
    if (p[0].revents & POLLIN) {
      const auto d = lmc.take();
      REQUIRE(d);
      if (d->id() == 7) lmc_frames.push_back(decode(d->bytes).frame);
    }
    if (p[1].revents & POLLIN) {
      const auto d = kept.take();
      REQUIRE(d);
      if (d->id() == 7) {
        kept_frames.push_back(decode(d->bytes).frame);
        if (++kept_count % 12 == 0) kept.send(10);
      }
    }
    if (p[2].revents & POLLIN) {
      const auto d = silent.take();
      REQUIRE(d);
      if (d->id() == 11) {
        CHECK(d->from_port == cmd_port);
        expired = true;
      } else if (d->id() == 7) {
        (expired ? silent_after_expiry : silent_last) = decode(d->bytes).frame;
      }
    }
  }
  CHECK(silent_last > 0);           // it was streamed to until it expired
  CHECK(silent_after_expiry == 0);  // and not after
  // One copy per frame to the DataPort, although three clients connected from 127.0.0.1, and
  // none lost past the expiry.
  REQUIRE(lmc_frames.size() > 2);
  for (std::size_t i = 1; i < lmc_frames.size(); ++i) REQUIRE(lmc_frames[i] == lmc_frames[i - 1] + 1);
  CHECK(lmc_frames.back() >= silent_last + 2 * kRateHz * kTimeoutS);
  REQUIRE_FALSE(kept_frames.empty());
  for (std::size_t i = 1; i < kept_frames.size(); ++i) REQUIRE(kept_frames[i] == kept_frames[i - 1] + 1);
  CHECK(kept_frames.back() > silent_last + kRateHz * kTimeoutS);
}

TEST_CASE("a client connecting from its DataPort socket gets each frame once and discovery subscribes nothing") {
  rig::test::SimProcess sim(kConfig);
  const uint16_t data_port = sim.ready()["natnet_data_port"].get<uint16_t>();
  // ROS1 mocap_optitrack / the Lorite libmotioncapture fork: one socket on 0.0.0.0:<DataPort>
  // sends the connect, so Motive's rule and the DataPort copy name the same endpoint.
  Udp ros = Udp::listener(port_of(sim), data_port);
  REQUIRE(ros.bound());
  Udp discovery(port_of(sim));
  discovery.send(14, connect_payload());
  REQUIRE_FALSE(discovery.recv(1).empty());
  ros.send(0);
  REQUIRE_FALSE(ros.recv(1).empty());
  int32_t prev = decode(ros.recv(7)).frame;
  for (int i = 0; i < 60; ++i) {  // 0.5 s: past the 0.25 s a subscribed client waits for frames
    const int32_t f = decode(ros.recv(7)).frame;
    REQUIRE(f == prev + 1);
    prev = f;
  }
  while (const auto d = discovery.take()) CHECK(d->id() != 7);
}
