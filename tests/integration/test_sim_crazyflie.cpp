// The simulated Crazyflie over real UDP (and CPX on its pseudo-terminal), driven the way cflib
// drives it (protocols/docs/crtp-notes.md §1.2): golden request/reply packets, TOCs, params,
// log blocks and their errors, motor thrust into the world, flow quality by surface, link loss,
// the e-stop watchdog and the motorPowerSet bypass.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <functional>
#include <map>

#include "protocols/crtp.hpp"
#include "sim_process.hpp"

namespace crtp = rig::protocols::crtp;

namespace {

const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

std::string hex(const std::string& s) {
  static const char* d = "0123456789abcdef";
  std::string o;
  for (unsigned char c : s) o += std::string{d[c >> 4], d[c & 15], ' '};
  return o.empty() ? o : o.substr(0, o.size() - 1);
}
std::string bytes(std::initializer_list<int> b) {
  std::string s;
  for (int x : b) s += static_cast<char>(x);
  return s;
}

class Link {
 public:
  explicit Link(const std::string& hostport) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<uint16_t>(std::stoi(hostport.substr(hostport.find(':') + 1))));
    ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
  }
  ~Link() { ::close(fd_); }
  void send(const std::string& d) { ::send(fd_, d.data(), d.size(), 0); }
  /// Next datagram whose first byte (header, link bits ignored) is in `headers`; "" on timeout.
  std::string recv(std::initializer_list<int> headers, int ms = 2000) {
    char buf[64];
    for (int waited = 0; waited < ms;) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) {
        waited += 50;
        continue;
      }
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) continue;
      for (int h : headers)
        if ((static_cast<uint8_t>(buf[0]) | 0x0C) == (h | 0x0C)) return std::string(buf, static_cast<std::size_t>(n));
    }
    return {};
  }
  std::string request(const std::string& d, int reply_header) {
    send(d);
    return recv({reply_header});
  }

 private:
  int fd_;
};

struct Toc {
  uint32_t crc = 0;
  std::map<std::string, crtp::TocItem> items;  // "group.name"
};

Toc fetch_toc(Link& l, int port) {
  const int req = port << 4 | 0x0C, rep = port << 4;
  const std::string info = l.request(bytes({req, 3}), rep);
  REQUIRE(info.size() >= 8);
  uint16_t n = 0;
  Toc t;
  std::memcpy(&n, info.data() + 2, 2);
  std::memcpy(&t.crc, info.data() + 4, 4);
  for (uint16_t id = 0; id < n; ++id) {
    const std::string r = l.request(bytes({req, 2, id & 0xff, id >> 8}), rep);
    const auto item = crtp::decode_toc_item(std::string_view(r).substr(1));
    REQUIRE(item);
    CHECK(item->id == id);
    CHECK(r.back() == '\0');  // cflib drops the last byte of the name field
    t.items[item->group + "." + item->name] = *item;
  }
  return t;
}

// cflib's connect: link source, protocol version, log reset, log TOC, memories, param TOC.
std::pair<Toc, Toc> connect(Link& l) {
  const std::string src = l.request(bytes({0xFD, 0x00}), 0xF1);
  REQUIRE(src.size() == 31);
  CHECK(src.substr(1, 18) == "Bitcraze Crazyflie");
  const std::string ver = l.request(bytes({0xDD, 0x00}), 0xD1);
  CHECK(hex(ver) == "dd 00 0c 00 00 00");  // protocol version 12 (reused packet keeps cflib's bits)
  CHECK(hex(l.request(bytes({0x5D, 0x05}), 0x51)) == "5d 05 00 00");
  Toc log = fetch_toc(l, 5);
  // Memories: the count, each one's info, then cflib reads the deck's one-wire memory.
  CHECK(hex(l.request(bytes({0x4C, 0x01}), 0x40)) == "40 01 06");
  const char* types[] = {"00", "12", "15", "01", "19", "20"};
  for (int id = 0; id < 6; ++id) {
    const std::string info = l.request(bytes({0x4C, 0x02, id}), 0x40);
    REQUIRE(info.size() == 16u);  // header, cmd, id, type, u32 size, 8-byte serial
    CHECK(hex(info.substr(0, 4)) == "40 02 0" + std::to_string(id) + " " + types[id]);
  }
  const std::string ow = l.request(bytes({0x4D, 3, 0, 0, 0, 0, 11}), 0x41);
  CHECK(hex(ow) == "41 03 00 00 00 00 00 eb 00 00 00 00 bc 0f b6 00 0c 01");  // Flow deck v2, crc ok
  Toc param = fetch_toc(l, 2);
  // cflib asks every parameter flagged extended for its extended type before "connected".
  for (const auto& [name, item] : param.items) {
    if (!(item.type & crtp::ptype::kExtended)) continue;
    INFO(name);
    CHECK(hex(l.request(bytes({0x2F, 0x07, item.id & 0xff, item.id >> 8}), 0x23)).substr(12) == "00 01");  // persistent
  }
  CHECK(log.crc != param.crc);  // cflib's TOC cache is keyed on the CRC alone
  return {log, param};
}

double truth(const rig::test::SimProcess& sim, const char* key) {
  return rig::test::control(sim.path("control"), {{"cmd", "truth"}})[key].get<double>();
}

}  // namespace

TEST_CASE("cflib's connect sequence: scan, TOCs, every param read with exact value sizes") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  l.send(std::string(1, '\xff'));
  CHECK(hex(l.recv({0xFF})) == "ff");
  auto [log, param] = connect(l);
  for (const char* v :
       {"motion.deltaX", "motion.deltaY", "motion.squal", "range.zrange", "stateEstimate.vx", "stateEstimate.vy",
        "stateEstimate.vz", "gyro.x", "gyro.y", "gyro.z", "acc.x", "acc.y", "acc.z", "pm.vbat"}) {
    INFO(v);
    CHECK(log.items.count(v));
  }
  CHECK(log.items["motion.deltaX"].type == crtp::ltype::kInt16);
  CHECK(log.items["range.zrange"].type == crtp::ltype::kUint16);
  CHECK(param.items["motorPowerSet.enable"].type == 0x28);
  CHECK(param.items["motorPowerSet.m1"].type == 0x29);
  for (const auto& [name, item] : param.items) {
    const std::string r = l.request(bytes({0x2D, item.id & 0xff, item.id >> 8}), 0x21);
    INFO(name);
    REQUIRE(r.size() == 4u + static_cast<std::size_t>(crtp::param_size(item.type)));
    CHECK(r[3] == 0);
  }
  // Unknown ids: the firmware's ENOENT forms.
  CHECK(hex(l.request(bytes({0x2D, 0xFF, 0x7F}), 0x21)) == "2d ff 7f 02");
  CHECK(hex(l.request(bytes({0x2C, 0x02, 0xFF, 0x7F}), 0x20)) == "20 02");
}

TEST_CASE("the parameters and log variables everyday scripts use, with the firmware's types") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  const std::map<std::string, int> params = {
      {"stabilizer.estimator", 0x28},   {"stabilizer.controller", 0x28}, {"stabilizer.stop", 0x28},
      {"kalman.resetEstimation", 0x28}, {"kalman.pNAcc_xy", 0x36},       {"firmware.revision0", 0x6A},
      {"firmware.revision1", 0x69},     {"firmware.modified", 0x68},     {"deck.bcFlow2", 0x68},
      {"deck.bcZRanger2", 0x68},        {"commander.enHighLevel", 0x28}, {"motion.disable", 0x08}};
  for (const auto& [name, type] : params) {
    INFO(name);
    REQUIRE(param.items.count(name));
    CHECK(param.items[name].type == type);
  }
  const auto est = param.items["stabilizer.estimator"].id;
  CHECK(hex(l.request(bytes({0x2D, est & 0xff, est >> 8}), 0x21)) ==
        "2d " + hex(bytes({est & 0xff, est >> 8})) + " 00 02");
  const std::map<std::string, int> logs = {{"stateEstimate.x", 7}, {"stateEstimate.z", 7}, {"pm.state", 4},
                                           {"pm.batteryLevel", 1}, {"supervisor.info", 2}, {"motor.m1", 2},
                                           {"range.zrange", 2},    {"motion.squal", 1}};
  for (const auto& [name, type] : logs) {
    INFO(name);
    REQUIRE(log.items.count(name));
    CHECK(log.items[name].type == type);
  }
}

TEST_CASE("param default values: V2 and V1 forms for a parameter, ENOENT for read-only and unknown ones") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  const auto est = param.items["stabilizer.estimator"].id, flow = param.items["motion.flowStdFixed"].id,
             rev = param.items["firmware.revision0"].id;
  const std::string e = hex(bytes({est & 0xff, est >> 8}));
  // The default is the flash initialiser (0: auto), not the value the deck set (2: Kalman).
  CHECK(hex(l.request(bytes({0x2F, 0x08, est & 0xff, est >> 8}), 0x23)) == "2f 08 " + e + " 00 00");
  CHECK(hex(l.request(bytes({0x2F, 0x06, est & 0xff, est >> 8}), 0x23)) == "2f 06 " + e + " 00");
  const std::string f = l.request(bytes({0x2F, 0x08, flow & 0xff, flow >> 8}), 0x23);
  REQUIRE(f.size() == 9u);
  float v = 0;
  std::memcpy(&v, f.data() + 5, 4);
  CHECK(v == 2.0f);
  CHECK(hex(l.request(bytes({0x2F, 0x08, rev & 0xff, rev >> 8}), 0x23)) ==
        "2f 08 " + hex(bytes({rev & 0xff, rev >> 8})) + " 02");
  CHECK(hex(l.request(bytes({0x2F, 0x08, 0xFF, 0x7F}), 0x23)) == "2f 08 ff 7f 02");
}

namespace {
uint16_t supervisor(Link& l) {
  const std::string r = l.request(bytes({0x9C, 0x0C}), 0x90);
  REQUIRE(r.size() == 4);
  uint16_t bits = 0;
  std::memcpy(&bits, r.data() + 2, 2);
  return bits;
}
std::string setpoint(const std::string& payload) {
  return std::string(1, '\x7C') + payload;
}
/// Follows supervisor.info in a 100 Hz log block (id 7) until `done(bits)`, for at most
/// `max_samples` samples (0 then): the drone's own stream is the event. A link echo every 10th
/// sample keeps the link alive, as cflib's 10 Hz pings do; echoes are not setpoints.
uint16_t follow_supervisor(Link& l, Toc& log, const std::function<bool(uint16_t)>& done, int max_samples = 1000) {
  const auto info = log.items["supervisor.info"].id;
  REQUIRE(hex(l.request(bytes({0x5D, 0x06, 0x07, 0x22, info & 0xff, info >> 8}), 0x51)) == "5d 06 07 00");
  REQUIRE(hex(l.request(bytes({0x5D, 0x03, 0x07, 1}), 0x51)) == "5d 03 07 00");
  for (int n = 0; n < max_samples; ++n) {
    const std::string d = l.recv({0x52});
    REQUIRE(!d.empty());
    const auto ld = crtp::decode_log_data(std::string_view(d).substr(1));
    REQUIRE(ld);
    if (n % 10 == 0) l.send(bytes({0xF0, 0x01}));
    if (ld->block != 7) continue;
    const auto bits = static_cast<uint16_t>(*crtp::unpack_log_value(ld->values, crtp::ltype::kUint16));
    if (done(bits)) return bits;
  }
  return 0;
}
}  // namespace

TEST_CASE("generic setpoints: stop stops the motors, hover and velocity run them, position too") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  connect(l);
  l.send(bytes({0x3C, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}));        // RPYT thrust 0: unlock
  l.send(bytes({0x3C, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x30, 0x75}));  // thrust 30000
  CHECK(supervisor(l) & crtp::supervisor::kIsFlying);
  CHECK(truth(sim, "thrust") == Approx(30000.0 / 65535).epsilon(1e-6));
  l.send(setpoint(crtp::encode_stop_setpoint()));  // cflib's send_stop_setpoint(): 7C 00
  supervisor(l);                                   // a round trip: the stop has been handled
  CHECK(truth(sim, "thrust") == 0.0);
  l.send(setpoint(crtp::encode_hover_setpoint(0.2f, 0, 0, 0.5f)));
  supervisor(l);
  CHECK(truth(sim, "thrust") == Approx(0.55).epsilon(1e-6));  // fixtures: the controller's hover thrust
  l.send(setpoint(crtp::encode_stop_setpoint()));
  l.send(setpoint(crtp::encode_velocity_world_setpoint(0.3f, 0, 0, 0)));
  supervisor(l);
  CHECK(truth(sim, "thrust") == Approx(0.55).epsilon(1e-6));
  l.send(setpoint(crtp::encode_position_setpoint(0, 0, 0.5f, 0)));
  l.send(setpoint(crtp::encode_stop_setpoint()));
  supervisor(l);
  CHECK(truth(sim, "thrust") == 0.0);
}

TEST_CASE("notify-setpoint-stop hands back to the high-level commander (no lock), and without it the watchdog locks") {
  const auto run = [](bool notify) {
    rig::test::SimProcess sim(kConfig);
    Link l(sim.path("crtp_udp"));
    auto [log, param] = connect(l);
    l.send(bytes({0x3C, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}));
    l.send(bytes({0x3C, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x30, 0x75}));
    l.send(setpoint(crtp::encode_stop_setpoint()));
    if (notify) l.send(std::string(1, '\x7D') + crtp::encode_notify_setpoint_stop(0));  // 7D 00 00 00 00 00
    // Until the drone has landed (isFlying clears 2 s after the motors) or locked.
    return follow_supervisor(
        l, log, [](uint16_t b) { return !(b & crtp::supervisor::kIsFlying) || (b & crtp::supervisor::kLocked); });
  };
  const uint16_t relaxed = run(true);
  CHECK(relaxed == 0x20E);
  const uint16_t silent = run(false);
  CHECK((silent & crtp::supervisor::kLocked) != 0);
}

TEST_CASE("motorPowerSet drives the world's thrust, read-only params get no reply") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  const auto m1 = param.items["motorPowerSet.m1"].id, en = param.items["motorPowerSet.enable"].id;
  const std::string w1 = bytes({0x2E, m1 & 0xff, m1 >> 8, 0x30, 0x75});  // m1 = 30000
  CHECK(l.request(w1, 0x22) == w1);                                      // the write is echoed unchanged
  CHECK(truth(sim, "thrust") == Approx(0.0));
  CHECK(l.request(bytes({0x2E, en & 0xff, en >> 8, 2}), 0x22).size() == 4);  // enable=2: m1 to all
  CHECK(truth(sim, "thrust") == Approx(30000.0 / 65535).epsilon(1e-6));
  const auto ro = param.items["deck.bcFlow2"].id;
  l.send(bytes({0x2E, ro & 0xff, ro >> 8, 0}));
  CHECK(l.recv({0x22}, 300).empty());
  // Set-by-name on a read-only param answers EACCES.
  std::string byname = std::string("\x2F\x00", 2) + "deck" + '\0' + "bcFlow2" + '\0' + '\x08' + '\x00';
  const std::string r = l.request(byname, 0x23);
  CHECK(static_cast<int>(r.back()) == 13);
}

TEST_CASE("log blocks: create and start, data at the period with the 24-bit timestamp, errno replies") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  const auto squal = log.items["motion.squal"].id, zr = log.items["range.zrange"].id,
             vx = log.items["stateEstimate.vx"].id;
  const std::string create =
      bytes({0x5D, 0x06, 0x01, 0x11, squal & 0xff, squal >> 8, 0x22, zr & 0xff, zr >> 8, 0x77, vx & 0xff, vx >> 8});
  CHECK(hex(l.request(create, 0x51)) == "5d 06 01 00");
  CHECK(hex(l.request(create, 0x51)) == "5d 06 01 11");                                       // EEXIST
  CHECK(hex(l.request(bytes({0x5D, 0x06, 0x02, 0x77, 0xFE, 0x7F}), 0x51)) == "5d 06 02 02");  // ENOENT
  std::string big = bytes({0x5D, 0x06, 0x03});
  for (int i = 0; i < 7; ++i) big += bytes({0x77, vx & 0xff, vx >> 8});  // 28 bytes > 26
  CHECK(hex(l.request(big, 0x51)) == "5d 06 03 07");                     // E2BIG
  CHECK(hex(l.request(bytes({0x5D, 0x03, 0x09, 5}), 0x51)) == "5d 03 09 02");
  CHECK(hex(l.request(bytes({0x5D, 0x03, 0x01, 5}), 0x51)) == "5d 03 01 00");  // every 50 ms
  std::vector<crtp::LogData> data;
  while (data.size() < 10) {
    const std::string d = l.recv({0x52});
    REQUIRE(!d.empty());
    const auto ld = crtp::decode_log_data(std::string_view(d).substr(1));
    REQUIRE(ld);
    REQUIRE(ld->values.size() == 7u);  // u8 + u16 + float
    data.push_back(*ld);
  }
  for (std::size_t i = 1; i < data.size(); ++i) {
    CHECK(((data[i].timestamp_ms - data[i - 1].timestamp_ms) & 0xFFFFFF) == Approx(50).margin(3));
  }
  const double zrange =
      *crtp::unpack_log_value(std::string_view(data.back().values).substr(1, 2), crtp::ltype::kUint16);
  CHECK(zrange == Approx(560).margin(10));  // mm, the flow deck's ToF at 0.56 m
  CHECK(hex(l.request(bytes({0x5D, 0x04, 0x01}), 0x51)) == "5d 04 01 00");
  CHECK(hex(l.request(bytes({0x5D, 0x00, 0x01}), 0x51)) == "5d 00 01 08");  // V1 create: ENOEXEC
}

// Log block 1 with motion.squal (a uint8), started with the given period in units of 10 ms.
template <class Toc>
void start_squal_block(Link& l, Toc& log, int period_10ms) {
  const auto squal = log.items["motion.squal"].id;
  l.request(bytes({0x5D, 0x06, 0x01, 0x11, squal & 0xff, squal >> 8}), 0x51);
  l.request(bytes({0x5D, 0x03, 0x01, period_10ms}), 0x51);
}

TEST_CASE("a 100 Hz log block over 10 s: 10 ms steps, 100.0 Hz on the drone's clock") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  start_squal_block(l, log, 1);  // period 10 ms
  std::vector<uint32_t> stamps;
  auto next_ping = std::chrono::steady_clock::now();
  while (stamps.size() < 1001) {
    if (std::chrono::steady_clock::now() >= next_ping) {  // the link stays alive, as cflib's 10 Hz pings keep it
      l.send(bytes({0xF0, 0x01}));                        // a link echo: any packet counts as link activity
      next_ping += std::chrono::milliseconds(100);
    }
    const std::string d = l.recv({0x52});
    REQUIRE(!d.empty());
    const auto ld = crtp::decode_log_data(std::string_view(d).substr(1));
    REQUIRE(ld);
    stamps.push_back(ld->timestamp_ms);
  }
  // Steps are 10 ms on the drone's clock, ±2 ms where its timestamp jitter (300 µs in sim.json)
  // and the ms truncation meet; a block re-armed after its callback would show steps up to 21 ms
  // and fall behind (93–99 Hz), which the total over 1000 periods shows.
  int off_grid = 0;
  std::string odd;
  for (std::size_t i = 1; i < stamps.size(); ++i) {
    const uint32_t step = (stamps[i] - stamps[i - 1]) & 0xFFFFFF;
    if (step < 8 || step > 12) {
      ++off_grid;
      odd += std::to_string(i) + ":" + std::to_string(step) + " ";
    }
  }
  INFO("steps off the grid (index:ms): " << odd);
  CHECK(off_grid == 0);
  CHECK(((stamps.back() - stamps.front()) & 0xFFFFFF) == Approx(10000).margin(3));  // 1000 periods: 100.0 Hz
}

TEST_CASE("optical flow quality follows the surface: poor on the table, good on carpet") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  start_squal_block(l, log, 1);  // every 10 ms
  auto mean_squal = [&] {
    double s = 0;
    for (int i = 0; i < 20; ++i) {
      const std::string d = l.recv({0x52});
      REQUIRE(d.size() == 6);
      s += static_cast<uint8_t>(d[5]);
    }
    return s / 20;
  };
  const double table = mean_squal();
  REQUIRE(rig::test::control(sim.path("control"), {{"cmd", "surface"}, {"name", "carpet"}})["ok"]);
  l.recv({0x52});  // one more period so the switch has reached the sensor
  l.recv({0x52});
  const double carpet = mean_squal();
  INFO("squal table " << table << " carpet " << carpet);
  CHECK(table < 40);
  CHECK(carpet > 100);
}

TEST_CASE("link loss deletes log blocks, the e-stop watchdog locks but motorPowerSet bypasses it") {
  rig::test::SimProcess sim(kConfig);
  Link l(sim.path("crtp_udp"));
  auto [log, param] = connect(l);
  start_squal_block(l, log, 5);
  REQUIRE_FALSE(l.recv({0x52}).empty());
  // Silence from the host: after the 1000 ms link timeout the firmware drops every block.
  std::string last;
  for (int i = 0; i < 100; ++i) {
    last = l.recv({0x52}, 400);
    if (last.empty()) break;
  }
  CHECK(last.empty());
  CHECK(truth(sim, "cf_log_blocks") == 0);

  // E-stop watchdog armed, then never refreshed: locked.
  const auto m1 = param.items["motorPowerSet.m1"].id, en = param.items["motorPowerSet.enable"].id;
  l.request(bytes({0x2E, m1 & 0xff, m1 >> 8, 0x10, 0x27}), 0x22);  // 10000
  l.request(bytes({0x2E, en & 0xff, en >> 8, 2}), 0x22);
  l.send(bytes({0x9D, 0x04}));
  // (The high-level commander's null setpoints keep the setpoint watchdog fed: only the e-stop
  // watchdog's 1000 ms can lock it here.)
  const uint16_t bits = follow_supervisor(l, log, [](uint16_t b) { return (b & crtp::supervisor::kLocked) != 0; });
  CHECK((bits & 64) != 0);                                               // locked
  CHECK((bits & 8) == 0);                                                // cannot fly
  CHECK(truth(sim, "thrust") == Approx(10000.0 / 65535).epsilon(1e-6));  // motorPowerSet still applies
}

TEST_CASE("CRTP over CPX on the serial link: sync tokens, system packets, a request") {
  rig::test::SimProcess sim(kConfig);
  rig::test::SerialClient s(sim.path("cf_serial"));
  const std::string hello =
      s.read_until([](const std::string& b) { return b.find(std::string("\xff\x00", 2)) != std::string::npos; });
  REQUIRE_FALSE(hello.empty());
  s.write(crtp::cpx::cts());
  s.write(std::string("\xff\x04\x19\x01\x21\x01\xc3", 7));  // enable the CRTP bridge
  s.write(std::string("\xff\x04\x19\x01\x20\x01\xc2", 7));  // client connected
  s.write(crtp::cpx::encode({crtp::cpx::kHost, crtp::cpx::kStm32, crtp::cpx::kCrtp, true, std::string("\xfd\x00", 2)}));
  crtp::cpx::Decoder dec;
  std::optional<crtp::cpx::Message> reply;
  s.read_until([&](const std::string& b) {
    dec = crtp::cpx::Decoder{};
    dec.feed(b);
    while (auto it = dec.poll())
      if (!it->cts) reply = it->message;
    return reply.has_value();
  });
  REQUIRE(reply);
  CHECK(reply->function == crtp::cpx::kCrtp);
  CHECK(reply->source == crtp::cpx::kStm32);
  CHECK(reply->data.substr(1, 18) == "Bitcraze Crazyflie");
}
