// The CRTP setpoint codec against cflib's own packets (cflib/crazyflie/commander.py struct
// formats, protocol >= 9) and the firmware's decoders (crtp_commander_generic.c): golden bytes
// written from those struct formats, decoded modes and values, and the sizes the firmware's
// ASSERT rejects.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>

#include "protocols/crtp.hpp"

namespace crtp = rig::protocols::crtp;
using Mode = crtp::Setpoint::Mode;

namespace {
std::string hex(const std::string& s) {
  static const char* d = "0123456789abcdef";
  std::string o;
  for (unsigned char c : s) o += std::string{d[c >> 4], d[c & 15], ' '};
  return o.empty() ? o : o.substr(0, o.size() - 1);
}
}  // namespace

TEST_CASE("generic setpoints: cflib's bytes, byte for byte") {
  // struct.pack('<B', 0): send_stop_setpoint()
  CHECK(hex(crtp::encode_stop_setpoint()) == "00");
  // struct.pack('<BI', 0, 0): send_notify_setpoint_stop(0), on channel 1
  CHECK(hex(crtp::encode_notify_setpoint_stop(0)) == "00 00 00 00 00");
  CHECK(hex(crtp::encode_notify_setpoint_stop(100)) == "00 64 00 00 00");
  // struct.pack('<Bffff', 8, 1.0, -0.5, 0.0, 90.0): send_velocity_world_setpoint
  CHECK(hex(crtp::encode_velocity_world_setpoint(1.0f, -0.5f, 0.0f, 90.0f)) ==
        "08 00 00 80 3f 00 00 00 bf 00 00 00 00 00 00 b4 42");
  // struct.pack('<Bffff', 10, 0.0, 0.0, 0.0, 0.5): send_hover_setpoint(vx, vy, yawrate, zdistance)
  CHECK(hex(crtp::encode_hover_setpoint(0, 0, 0, 0.5f)) == "0a 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 3f");
  // struct.pack('<Bffff', 7, 1.0, 2.0, 0.5, 45.0): send_position_setpoint (yaw in degrees)
  CHECK(hex(crtp::encode_position_setpoint(1.0f, 2.0f, 0.5f, 45.0f)) ==
        "07 00 00 80 3f 00 00 00 40 00 00 00 3f 00 00 34 42");
}

TEST_CASE("generic setpoints decode into the firmware's modes") {
  const auto stop = crtp::decode_generic_setpoint(crtp::encode_stop_setpoint());
  REQUIRE(stop);
  CHECK(stop->stop());
  const auto hover = crtp::decode_generic_setpoint(crtp::encode_hover_setpoint(0.2f, 0, 10, 0.5f));
  REQUIRE(hover);
  CHECK(hover->z == Mode::kAbs);
  CHECK(hover->x == Mode::kVelocity);
  CHECK(hover->velocity_body);
  CHECK(hover->position[2] == Approx(0.5));
  CHECK(hover->attitude_rate[2] == Approx(10));
  CHECK_FALSE(hover->stop());
  const auto vel = crtp::decode_generic_setpoint(crtp::encode_velocity_world_setpoint(0.3f, 0, 0, -5));
  REQUIRE(vel);
  CHECK((vel->x == Mode::kVelocity && vel->z == Mode::kVelocity && !vel->velocity_body));
  CHECK(vel->velocity[0] == Approx(0.3));
  // The legacy form (protocol <= 8) carries the yaw rate negated.
  std::string legacy = crtp::encode_velocity_world_setpoint(0.3f, 0, 0, 5);
  legacy[0] = static_cast<char>(crtp::generic::kLegacyVelocityWorld);
  CHECK(crtp::decode_generic_setpoint(legacy)->attitude_rate[2] == Approx(-5));
  const auto pos = crtp::decode_generic_setpoint(crtp::encode_position_setpoint(1, 2, 0.5f, 45));
  REQUIRE(pos);
  CHECK((pos->x == Mode::kAbs && pos->yaw == Mode::kAbs));
  CHECK(pos->attitude[2] == Approx(45));
  // An unknown type: the firmware submits its zeroed setpoint, a stop.
  CHECK(crtp::decode_generic_setpoint(std::string(1, '\x0C'))->stop());
}

TEST_CASE("a generic setpoint of the wrong size is rejected (the firmware's ASSERT reboots it)") {
  std::string shortened = crtp::encode_hover_setpoint(0, 0, 0, 0.5f);
  shortened.pop_back();
  CHECK_FALSE(crtp::decode_generic_setpoint(shortened));
  CHECK_FALSE(crtp::decode_generic_setpoint(crtp::encode_position_setpoint(0, 0, 0, 0) + "x"));
  CHECK_FALSE(crtp::decode_generic_setpoint(""));
}

TEST_CASE("integer log and parameter values saturate at their type's range") {
  auto log = [](uint8_t t, double v) {
    std::string o;
    crtp::pack_log_value(o, t, v);
    return *crtp::unpack_log_value(o, t);
  };
  auto param = [](uint8_t t, double v) {
    std::string o;
    crtp::pack_param_value(o, t, v);
    return *crtp::unpack_param_value(o, t);
  };
  // Before, these wrapped once they were cast to 64 bits: 300 packed as 44, 3e9 went negative.
  CHECK(log(crtp::ltype::kUint8, 300) == 255);
  CHECK(log(crtp::ltype::kUint8, -4) == 0);
  CHECK(log(crtp::ltype::kInt8, -1e30) == -128);
  CHECK(log(crtp::ltype::kInt16, 40000.7) == 32767);
  CHECK(log(crtp::ltype::kInt32, 3e9) == 2147483647);
  CHECK(log(crtp::ltype::kUint32, NAN) == 0);
  CHECK(log(crtp::ltype::kInt16, -123.9) == -123);  // in range: truncated towards 0, as a C cast
  CHECK(param(crtp::ptype::kUint8, 256) == 255);
  CHECK(param(crtp::ptype::kInt32, -3e9) == -2147483648.0);
  CHECK(param(crtp::ptype::kUint32, 5e9) == 4294967295.0);
}

TEST_CASE("fp16 log values: the firmware's encoder (no subnormals, NaN 0x7E00) and cflib's IEEE decoder") {
  auto pack = [](double v) {
    std::string o;
    crtp::pack_log_value(o, crtp::ltype::kFp16, v);
    REQUIRE(o.size() == 2);
    return hex(o);
  };
  auto unpack = [](uint16_t h) {
    const std::string b{static_cast<char>(h & 0xff), static_cast<char>(h >> 8)};
    return *crtp::unpack_log_value(b, crtp::ltype::kFp16);
  };
  CHECK(pack(1.5) == "00 3e");
  CHECK(pack(1.0 + std::ldexp(1.0, -11)) == "01 3c");  // the bit below the mantissa rounds up
  CHECK(pack(NAN) == "00 7e");
  CHECK(pack(1e6) == "00 7c");
  CHECK(pack(-1e6) == "00 fc");
  CHECK(pack(1e-6) == "00 00");  // below the normal range: zero
  CHECK(unpack(0x3e00) == 1.5);
  CHECK(unpack(0x7c00) == INFINITY);  // not 65536: exponent 31 is inf/NaN
  CHECK(unpack(0xfc00) == -INFINITY);
  CHECK(std::isnan(unpack(0x7e00)));
  CHECK(std::isnan(unpack(0xff00)));
  CHECK(unpack(0x0001) == std::ldexp(1.0, -24));  // a subnormal
  CHECK(unpack(0x8200) == -std::ldexp(1.0, -15));
}
