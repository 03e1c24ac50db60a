// The Crazyradio codec against protocols/vectors/crazyradio_usb.txt (hand-written from the
// published USB protocol and the Crazyflie nRF firmware's safelink): control transfers and IN
// transfers byte for byte, and a safelink session with a lost ACK replayed through both halves,
// the host's stamping and the Crazyflie's ESB receiver.
#include <catch2/catch.hpp>

#include <fstream>
#include <map>
#include <sstream>

#include "protocols/crazyradio.hpp"

namespace cr = rig::protocols::crazyradio;

namespace {

std::string unhex(const std::string& text) {
  std::istringstream in(text);
  std::string out, byte;
  while (in >> byte) out.push_back(static_cast<char>(std::stoi(byte, nullptr, 16)));
  return out;
}

struct Vectors {
  std::map<std::string, std::string> setups, ins;
  std::vector<std::pair<char, std::string>> session;  ///< '>', '<' or '!' and its bytes
};

Vectors load() {
  std::ifstream f(std::string(RIG_SOURCE_DIR) + "/protocols/vectors/crazyradio_usb.txt");
  REQUIRE(f);
  Vectors v;
  std::string line;
  bool in_session = false;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line == "session" || line == "end") {
      in_session = line == "session";
      continue;
    }
    if (in_session) {
      v.session.emplace_back(line[0], unhex(line.substr(1)));
      continue;
    }
    const auto colon = line.find(" : ");
    REQUIRE(colon != std::string::npos);
    const auto sp = line.find(' ');
    auto& into = line.substr(0, sp) == "setup" ? v.setups : v.ins;
    into[line.substr(sp + 1, colon - sp - 1)] = unhex(line.substr(colon + 3));
  }
  return v;
}

std::string payload_of(const std::string& in) {
  return cr::Ack::parse(in)->payload;
}

}  // namespace

TEST_CASE("crazyradio control transfers match the vectors byte for byte") {
  const Vectors v = load();
  REQUIRE(v.setups.size() == 10);
  const cr::Uri u = *cr::parse_uri("radio://0/80/2M/E7E7E7E701");
  CHECK(cr::set_data_rate(cr::DataRate::k2M).bytes() == v.setups.at("rate-2M"));
  CHECK(cr::set_data_rate(cr::DataRate::k250K).bytes() == v.setups.at("rate-250K"));
  CHECK(cr::set_channel(80).bytes() == v.setups.at("channel-80"));
  CHECK(cr::set_cont_carrier(false).bytes() == v.setups.at("carrier-off"));
  CHECK(cr::set_address(cr::kDefaultAddress).bytes() == v.setups.at("address-E7E7E7E7E7"));
  CHECK(cr::set_address(u.address).bytes() == v.setups.at("address-E7E7E7E701"));
  CHECK(cr::set_power(cr::Power::k0dBm).bytes() == v.setups.at("power-0dBm"));
  CHECK(cr::set_arc(3).bytes() == v.setups.at("arc-3"));
  CHECK(cr::set_ard_bytes(32).bytes() == v.setups.at("ard-32-bytes"));
  CHECK(cr::set_ack_enable(true).bytes() == v.setups.at("ack-on"));
  for (const auto& [name, bytes] : v.setups) {
    INFO(name);
    const auto s = cr::Setup::parse(bytes);
    REQUIRE(s);
    CHECK(s->bytes() == bytes);
  }
  // The open sequence: cflib's reset, then the URI's rate, channel and address.
  const auto seq = cr::configure(u, 3);
  REQUIRE(seq.size() == 8);
  CHECK(seq[0].bytes() == v.setups.at("rate-2M"));
  CHECK(seq[1].bytes() == v.setups.at("channel-80"));
  CHECK(seq[3].bytes() == v.setups.at("address-E7E7E7E701"));
  CHECK(seq[7].bytes() == v.setups.at("ack-on"));
  // A setup that lies about its data stage is refused.
  CHECK_FALSE(cr::Setup::parse(v.setups.at("address-E7E7E7E7E7").substr(0, 10)));
  CHECK_FALSE(cr::Setup::parse("\x40\x01"));
}

TEST_CASE("crazyradio IN transfers: status byte and ACK payload") {
  const Vectors v = load();
  const auto none = cr::Ack::parse(v.ins.at("no-ack"));
  REQUIRE(none);
  CHECK_FALSE(none->ack);
  CHECK(none->payload.empty());
  const auto rpd = *cr::Ack::parse(v.ins.at("null-ack-rpd-2-retries"));
  CHECK(rpd.ack);
  CHECK(rpd.power_detector);
  CHECK(rpd.retries == 2);
  CHECK(cr::link::is_link_layer(static_cast<uint8_t>(rpd.payload[0])));
  const auto data = *cr::Ack::parse(v.ins.at("log-data-15-retries"));
  CHECK(data.retries == 15);
  CHECK_FALSE(data.power_detector);
  CHECK_FALSE(cr::link::is_link_layer(static_cast<uint8_t>(data.payload[0])));
  CHECK(cr::link::is_safelink_echo(payload_of(v.ins.at("safelink-echo"))));
  for (const auto& [name, bytes] : v.ins) {
    INFO(name);
    CHECK(cr::Ack::parse(bytes)->bytes() == bytes);
  }
  CHECK_FALSE(cr::Ack::parse(""));
  // The dongle never returns more than a radio packet.
  CHECK(cr::Ack::parse("\x01" + std::string(40, 'x'))->payload.size() == cr::kMaxPacket);
}

TEST_CASE("a safelink session with a lost ACK replays through both halves") {
  const Vectors v = load();
  REQUIRE(v.session.size() == 13);
  cr::HostSafelink host;
  cr::CrazyflieEsb cf(16);
  REQUIRE(cf.queue(unhex("50 03 01 00")));
  REQUIRE(cf.queue(unhex("52 01 10 27 00 aa")));
  std::vector<std::string> delivered, received;
  std::string sent;
  bool air_lost = false, enabled = false;
  for (const auto& [dir, bytes] : v.session) {
    if (dir == '>') {
      // The host's packet as the vector has it: the raw command for the first, else stamped.
      const std::string raw = enabled ? host.stamp(bytes) : bytes;
      CHECK(raw == bytes);
      sent = raw;
      continue;
    }
    if (dir == '!') {
      air_lost = true;
      continue;
    }
    const auto reply = cf.on_uplink(sent);  // the Crazyflie always heard this uplink
    if (reply.uplink && !cr::link::is_link_layer(static_cast<uint8_t>((*reply.uplink)[0])))
      delivered.push_back(*reply.uplink);
    const auto in = *cr::Ack::parse(bytes);
    if (air_lost) {
      CHECK_FALSE(in.ack);
      air_lost = false;
      continue;
    }
    CHECK(reply.ack_payload == in.payload);
    if (!enabled) {
      enabled = cr::link::is_safelink_echo(in.payload);
      REQUIRE(enabled);
      host.start();
      continue;
    }
    if (host.accept(in) && !cr::link::is_link_layer(static_cast<uint8_t>(in.payload[0])))
      received.push_back(in.payload);
  }
  // Each packet once in each direction, however many times the air lost it.
  REQUIRE(delivered.size() == 1);
  CHECK(static_cast<uint8_t>(delivered[0][0]) == 0x30);
  REQUIRE(received.size() == 2);
  CHECK(received[0] == unhex("50 03 01 00"));
  CHECK(received[1] == unhex("56 01 10 27 00 aa"));
  CHECK(cf.queued() == 0);
}

TEST_CASE("without safelink every uplink is new and every ACK moves the queue on") {
  cr::CrazyflieEsb cf(2);
  CHECK(cf.queue("\x52\x01"));
  CHECK(cf.queue("\x52\x02"));
  CHECK_FALSE(cf.queue("\x52\x03"));  // full: the firmware drops it
  CHECK(cf.on_uplink("\x30\x00").uplink);
  CHECK(cf.on_uplink("\xff").ack_payload == "\x52\x02");
  CHECK(cf.on_uplink("\xff").uplink);                                // polls reach the firmware too: link activity
  CHECK_FALSE(cf.on_uplink(std::string("\xff\x05\x00", 3)).uplink);  // safelink requests do not
  CHECK(cr::link::is_link_layer(static_cast<uint8_t>(cf.on_uplink("\xff").ack_payload[0])));
}

TEST_CASE("radio URIs: cflib's forms and named errors") {
  const auto u = cr::parse_uri("radio://0/80/2M/E7E7E7E7E7");
  REQUIRE(u);
  CHECK(u->index == 0);
  CHECK(u->channel == 80);
  CHECK(u->rate == cr::DataRate::k2M);
  CHECK(u->address == cr::kDefaultAddress);
  CHECK(u->to_string() == "radio://0/80/2M/E7E7E7E7E7");
  const auto s = cr::parse_uri("radio://a1b2c3/10/250K/1");
  REQUIRE(s);
  CHECK(s->serial == "A1B2C3");
  CHECK(s->address == cr::Address{0, 0, 0, 0, 1});  // left-padded as cflib does
  CHECK(s->to_string() == "radio://A1B2C3/10/250K/0000000001");
  std::string why;
  CHECK_FALSE(cr::parse_uri("radio://0/130/2M", &why));
  CHECK(why == "channel must be 0..125, not '130'");
  CHECK_FALSE(cr::parse_uri("radio://0/80/3M", &why));
  CHECK(why == "rate must be 250K, 1M or 2M, not '3M'");
  CHECK_FALSE(cr::parse_uri("radio://0/80/2M/XYZ", &why));
  CHECK(why == "address must be 1..10 hex digits, not 'XYZ'");
  CHECK_FALSE(cr::parse_uri("radio://0/80", &why));
  CHECK(why.find("radio://DEV/CHANNEL/RATE") != std::string::npos);
  CHECK_FALSE(cr::parse_uri("udp://0/80/2M", &why));
}
