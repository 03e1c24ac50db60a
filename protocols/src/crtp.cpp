#include "protocols/crtp.hpp"

#include <cmath>
#include <cstring>
#include <limits>

namespace rig::protocols::crtp {
namespace {

template <class T>
void put(std::string& o, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  o.append(b, sizeof(T));
}
template <class T>
T get(std::string_view s) {
  T v{};
  std::memcpy(&v, s.data(), sizeof(T));
  return v;
}

// A value to an integer type T as a C cast truncates it (towards 0), but saturating at T's range
// instead of the undefined behaviour beyond it (NaN: 0): 300 packs as 255 in a uint8, -1e30 as
// -128 in an int8.
template <class T>
T saturate(double v) {
  if (!(v == v)) return 0;
  // 2^digits exactly: the first value beyond T (T's max itself may not be a double).
  constexpr double kBeyond = static_cast<double>(uint64_t{1} << (std::numeric_limits<T>::digits - 1)) * 2.0;
  if (v >= kBeyond) return std::numeric_limits<T>::max();
  if (v <= static_cast<double>(std::numeric_limits<T>::min())) return std::numeric_limits<T>::min();
  return static_cast<T>(v);
}

// The firmware's float → fp16 for log variables (its single2half in utils/num.c): NaN is 0x7E00,
// beyond the half range ±inf, below 2^-15 zero (no subnormals), else the top 10 mantissa bits
// plus the next bit as rounding, ORed (not added) onto the exponent as the firmware does.
uint16_t to_half(float f) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  const uint32_t sign = x >> 31, exp = (x >> 23) & 0xff;
  if (exp == 255 && (x & 0x7fffff)) return 0x7E00;
  if (exp > 127 + 15) return sign ? 0xFC00 : 0x7C00;
  if (exp < 127 - 15) return 0;
  return static_cast<uint16_t>(sign << 15 | (exp - 127 + 15) << 10 | (((x >> 13) & 0x3FF) + ((x >> 12) & 1)));
}
// fp16 → float as the host decodes it (cflib: Python's IEEE 754 binary16): subnormals,
// infinities and NaN included.
float from_half(uint16_t h) {
  const float sign = (h & 0x8000) ? -1.0f : 1.0f;
  const int exp = (h >> 10) & 0x1f;
  const auto mant = static_cast<float>(h & 0x3ff);
  if (exp == 0) return sign * std::ldexp(mant, -24);
  if (exp == 31) return (h & 0x3ff) ? std::numeric_limits<float>::quiet_NaN() : sign * INFINITY;
  return sign * std::ldexp(1.0f + mant / 1024.0f, exp - 15);
}

}  // namespace

std::optional<Packet> parse(std::string_view b) {
  if (b.empty() || b.size() > 1 + kMaxPayload) return std::nullopt;
  const auto h = static_cast<uint8_t>(b[0]);
  return Packet{static_cast<uint8_t>(h >> 4), static_cast<uint8_t>(h & 3), std::string(b.substr(1)),
                (h & 0x0C) == 0x0C};
}

int param_size(uint8_t type) {
  return 1 << (type & 0x03);
}

int log_size(uint8_t t) {
  switch (t & 0x0F) {
    case ltype::kUint8:
    case ltype::kInt8:
      return 1;
    case ltype::kUint16:
    case ltype::kInt16:
    case ltype::kFp16:
      return 2;
    case ltype::kUint32:
    case ltype::kInt32:
    case ltype::kFloat:
      return 4;
    default:
      return 0;
  }
}

void pack_log_value(std::string& o, uint8_t t, double v) {
  switch (t & 0x0F) {
    case ltype::kUint8:
      put<uint8_t>(o, saturate<uint8_t>(v));
      break;
    case ltype::kUint16:
      put<uint16_t>(o, saturate<uint16_t>(v));
      break;
    case ltype::kUint32:
      put<uint32_t>(o, saturate<uint32_t>(v));
      break;
    case ltype::kInt8:
      put<int8_t>(o, saturate<int8_t>(v));
      break;
    case ltype::kInt16:
      put<int16_t>(o, saturate<int16_t>(v));
      break;
    case ltype::kInt32:
      put<int32_t>(o, saturate<int32_t>(v));
      break;
    case ltype::kFloat:
      put<float>(o, static_cast<float>(v));
      break;
    case ltype::kFp16:
      put<uint16_t>(o, to_half(static_cast<float>(v)));
      break;
    default:
      break;
  }
}

std::optional<double> unpack_log_value(std::string_view b, uint8_t t) {
  if (static_cast<int>(b.size()) < log_size(t) || log_size(t) == 0) return std::nullopt;
  switch (t & 0x0F) {
    case ltype::kUint8:
      return get<uint8_t>(b);
    case ltype::kUint16:
      return get<uint16_t>(b);
    case ltype::kUint32:
      return get<uint32_t>(b);
    case ltype::kInt8:
      return get<int8_t>(b);
    case ltype::kInt16:
      return get<int16_t>(b);
    case ltype::kInt32:
      return get<int32_t>(b);
    case ltype::kFloat:
      return get<float>(b);
    case ltype::kFp16:
      return from_half(get<uint16_t>(b));
    default:
      return std::nullopt;
  }
}

void pack_param_value(std::string& o, uint8_t t, double v) {
  const bool fl = t & 0x04, un = t & 0x08;
  const int n = param_size(t);
  if (fl) {
    if (n == 4)
      put<float>(o, static_cast<float>(v));
    else if (n == 8)
      put<double>(o, v);
    else
      put<uint16_t>(o, to_half(static_cast<float>(v)));
    return;
  }
  if (n == 1) un ? put<uint8_t>(o, saturate<uint8_t>(v)) : put<int8_t>(o, saturate<int8_t>(v));
  if (n == 2) un ? put<uint16_t>(o, saturate<uint16_t>(v)) : put<int16_t>(o, saturate<int16_t>(v));
  if (n == 4) un ? put<uint32_t>(o, saturate<uint32_t>(v)) : put<int32_t>(o, saturate<int32_t>(v));
  if (n == 8) un ? put<uint64_t>(o, saturate<uint64_t>(v)) : put<int64_t>(o, saturate<int64_t>(v));
}

std::optional<double> unpack_param_value(std::string_view b, uint8_t t) {
  const int n = param_size(t);
  if (static_cast<int>(b.size()) != n) return std::nullopt;
  if (t & 0x04) {
    if (n == 4) return get<float>(b);
    if (n == 8) return get<double>(b);
    if (n == 2) return from_half(get<uint16_t>(b));
    return std::nullopt;
  }
  const bool un = t & 0x08;
  if (n == 1) return un ? static_cast<double>(get<uint8_t>(b)) : get<int8_t>(b);
  if (n == 2) return un ? static_cast<double>(get<uint16_t>(b)) : get<int16_t>(b);
  if (n == 4) return un ? static_cast<double>(get<uint32_t>(b)) : get<int32_t>(b);
  return un ? static_cast<double>(get<uint64_t>(b)) : static_cast<double>(get<int64_t>(b));
}

std::string encode_toc_item(const TocItem& t) {
  std::string o(1, static_cast<char>(toc::kGetItemV2));
  put<uint16_t>(o, t.id);
  o += static_cast<char>(t.type);
  o += t.group;
  o += '\0';
  o += t.name;
  o += '\0';
  return o;
}

std::optional<TocItem> decode_toc_item(std::string_view d) {
  if (d.size() < 6 || static_cast<uint8_t>(d[0]) != toc::kGetItemV2) return std::nullopt;
  TocItem t;
  t.id = get<uint16_t>(d.substr(1));
  t.type = static_cast<uint8_t>(d[3]);
  const auto g_end = d.find('\0', 4);
  if (g_end == std::string_view::npos) return std::nullopt;
  const auto n_end = d.find('\0', g_end + 1);
  if (n_end == std::string_view::npos) return std::nullopt;
  t.group = std::string(d.substr(4, g_end - 4));
  t.name = std::string(d.substr(g_end + 1, n_end - g_end - 1));
  return t;
}

std::optional<LogData> decode_log_data(std::string_view d) {
  if (d.size() < 4) return std::nullopt;
  LogData l;
  l.block = static_cast<uint8_t>(d[0]);
  l.timestamp_ms = static_cast<uint8_t>(d[1]) | static_cast<uint32_t>(static_cast<uint8_t>(d[2])) << 8 |
                   static_cast<uint32_t>(static_cast<uint8_t>(d[3])) << 16;
  l.values = std::string(d.substr(4));
  return l;
}

std::string encode_log_data(const LogData& l) {
  std::string o(1, static_cast<char>(l.block));
  o += static_cast<char>(l.timestamp_ms & 0xff);
  o += static_cast<char>((l.timestamp_ms >> 8) & 0xff);
  o += static_cast<char>((l.timestamp_ms >> 16) & 0xff);
  return o + l.values;
}

namespace cpx {

std::string cts() {
  return std::string("\xff\x00", 2);
}

std::string encode(const Message& m) {
  std::string wire;
  wire += static_cast<char>((m.last ? 0x40 : 0) | (m.source & 7) << 3 | (m.destination & 7));
  wire += static_cast<char>(m.function & 0x3f);
  wire += m.data;
  std::string f;
  f += '\xff';
  f += static_cast<char>(wire.size());
  f += wire;
  uint8_t x = 0;
  for (char c : f) x ^= static_cast<uint8_t>(c);
  f += static_cast<char>(x);
  return f;
}

void Decoder::feed(std::string_view b) {
  buf_.append(b);
  std::size_t p = 0;
  while (p < buf_.size()) {
    if (static_cast<uint8_t>(buf_[p]) != 0xff) {
      ++resyncs_;
      ++p;
      continue;
    }
    if (p + 2 > buf_.size()) break;
    const auto len = static_cast<uint8_t>(buf_[p + 1]);
    if (len == 0) {
      out_.push_back(Item{true, {}});
      p += 2;
      continue;
    }
    if (len < 2 || len > kMaxWire) {
      ++resyncs_;
      ++p;
      continue;
    }
    if (p + 2 + len + 1 > buf_.size()) break;
    uint8_t x = 0;
    for (std::size_t i = p; i < p + 2 + len; ++i) x ^= static_cast<uint8_t>(buf_[i]);
    if (x != static_cast<uint8_t>(buf_[p + 2 + len])) {
      ++checksum_errors_;
      ++p;
      continue;
    }
    Item it;
    const auto h0 = static_cast<uint8_t>(buf_[p + 2]), h1 = static_cast<uint8_t>(buf_[p + 3]);
    it.message.last = (h0 & 0x40) != 0;
    it.message.source = (h0 >> 3) & 7;
    it.message.destination = h0 & 7;
    it.message.function = h1 & 0x3f;
    it.message.data = buf_.substr(p + 4, len - 2);
    out_.push_back(std::move(it));
    p += 2 + len + 1;
  }
  buf_.erase(0, p);
}

std::optional<Decoder::Item> Decoder::poll() {
  if (next_ >= out_.size()) {
    out_.clear();
    next_ = 0;
    return std::nullopt;
  }
  return std::move(out_[next_++]);
}

}  // namespace cpx
}  // namespace rig::protocols::crtp

// --- setpoints -------------------------------------------------------------------------------
namespace rig::protocols::crtp {
namespace {
float f32(std::string_view d, std::size_t off) {
  float v = 0;
  std::memcpy(&v, d.data() + off, 4);
  return v;
}
std::string floats(uint8_t type, std::initializer_list<float> v) {
  std::string o(1, static_cast<char>(type));
  for (float f : v) o.append(reinterpret_cast<const char*>(&f), 4);
  return o;
}
/// The payload size each generic type's decoder asserts (crtp_commander_generic.c structs);
/// 0: variable (cppmEmu), checked by its decoder.
constexpr std::size_t kGenericSize[generic::kTypeCount] = {0, 16, 16, 0, 16, 16, 28, 16, 16, 16, 16, 15};
}  // namespace

bool Setpoint::stop() const {
  const auto off = Mode::kDisable;
  return x == off && y == off && z == off && roll == off && pitch == off && yaw == off && thrust == 0;
}

std::optional<Setpoint> decode_generic_setpoint(std::string_view d) {
  using M = Setpoint::Mode;
  namespace G = generic;
  if (d.empty()) return std::nullopt;
  const uint8_t type = static_cast<uint8_t>(d[0]);
  const std::string_view p = d.substr(1);
  Setpoint s;
  if (type >= G::kTypeCount || type == G::kStop) return s;  // zeroed: motors off
  if (type == G::kCppmEmu) {
    if (p.size() < 9 || p.size() > 9 + 2 * 10) return std::nullopt;  // header + 4 channels + aux
  } else if (p.size() != kGenericSize[type]) {
    return std::nullopt;
  }
  switch (type) {
    case G::kVelocityWorld:
    case G::kLegacyVelocityWorld:
      s.x = s.y = s.z = s.yaw = M::kVelocity;
      s.velocity[0] = f32(p, 0), s.velocity[1] = f32(p, 4), s.velocity[2] = f32(p, 8);
      s.attitude_rate[2] = (type == G::kLegacyVelocityWorld ? -1 : 1) * f32(p, 12);
      break;
    case G::kHover:
    case G::kLegacyHover:
      s.x = s.y = s.yaw = M::kVelocity;
      s.z = M::kAbs;
      s.velocity_body = true;
      s.velocity[0] = f32(p, 0), s.velocity[1] = f32(p, 4);
      s.attitude_rate[2] = (type == G::kLegacyHover ? -1 : 1) * f32(p, 8);
      s.position[2] = f32(p, 12);
      break;
    case G::kPosition:
      s.x = s.y = s.z = s.yaw = M::kAbs;
      s.position[0] = f32(p, 0), s.position[1] = f32(p, 4), s.position[2] = f32(p, 8);
      s.attitude[2] = f32(p, 12);
      break;
    case G::kZDistance:
    case G::kLegacyZDistance:
      s.roll = s.pitch = s.z = M::kAbs;
      s.yaw = M::kVelocity;
      s.attitude[0] = f32(p, 0), s.attitude[1] = f32(p, 4);
      s.attitude_rate[2] = (type == G::kLegacyZDistance ? -1 : 1) * f32(p, 8);
      s.position[2] = f32(p, 12);
      break;
    case G::kAltHold:
      s.roll = s.pitch = M::kAbs;
      s.z = s.yaw = M::kVelocity;
      s.attitude[0] = f32(p, 0), s.attitude[1] = f32(p, 4);
      s.attitude_rate[2] = f32(p, 8);
      s.velocity[2] = f32(p, 12);
      break;
    case G::kManual: {
      const bool rate = p[14] != 0;
      s.roll = s.pitch = rate ? M::kVelocity : M::kAbs;
      s.yaw = M::kVelocity;
      (rate ? s.attitude_rate : s.attitude)[0] = f32(p, 0);
      (rate ? s.attitude_rate : s.attitude)[1] = -f32(p, 4);
      s.attitude_rate[2] = f32(p, 8);
      uint16_t t = 0;
      std::memcpy(&t, p.data() + 12, 2);
      s.thrust = t;
      break;
    }
    default:  // cppmEmu, fullState: a controlled setpoint the rig does not model in detail
      s.x = s.y = s.z = M::kAbs;
      s.roll = s.pitch = M::kAbs;
      s.yaw = M::kVelocity;
      break;
  }
  return s;
}

std::string encode_stop_setpoint() {
  return std::string(1, static_cast<char>(generic::kStop));
}
std::string encode_notify_setpoint_stop(uint32_t remain_valid_ms) {
  std::string o(1, static_cast<char>(generic::kNotifySetpointsStop));
  o.append(reinterpret_cast<const char*>(&remain_valid_ms), 4);
  return o;
}
std::string encode_velocity_world_setpoint(float vx, float vy, float vz, float yawrate) {
  return floats(generic::kVelocityWorld, {vx, vy, vz, yawrate});
}
std::string encode_hover_setpoint(float vx, float vy, float yawrate, float z) {
  return floats(generic::kHover, {vx, vy, yawrate, z});
}
std::string encode_position_setpoint(float x, float y, float z, float yaw) {
  return floats(generic::kPosition, {x, y, z, yaw});
}
}  // namespace rig::protocols::crtp
