// The simulated Crazyflie's parameters: the TOC a Crazyflie 2.1 with a Flow deck v2 serves for
// the groups rigs and everyday scripts use (types and access as the firmware declares them,
// protocols/docs/crtp-notes.md §6), and the param port: TOC, read, write, and the misc channel
// (set by name, default values, extended types; replies reuse the request packet).
#include <cstring>

#include "crazyflie_bytes.hpp"
#include "sim/devices/crazyflie_device.hpp"

namespace rig::sim {
namespace crtp = protocols::crtp;
using crtp::Packet;
using namespace cfbytes;

std::vector<Crazyflie::Param> Crazyflie::param_table() {
  namespace P = crtp::ptype;
  constexpr uint8_t kRw8 = P::kUint8 | P::kCore, kRo8 = P::kUint8 | P::kReadOnly | P::kCore;
  constexpr uint8_t kPersistentFloat = P::kFloat | P::kExtended | P::kCore;
  // {group, name, type, value, default}: the default is the variable's initialiser in flash;
  // read-only parameters have none (the firmware answers ENOENT).
  return {
      {"motorPowerSet", "enable", kRw8, 0, 0},
      {"motorPowerSet", "m1", P::kUint16 | P::kCore, 0, 0},
      {"motorPowerSet", "m2", P::kUint16 | P::kCore, 0, 0},
      {"motorPowerSet", "m3", P::kUint16 | P::kCore, 0, 0},
      {"motorPowerSet", "m4", P::kUint16 | P::kCore, 0, 0},
      {"stabilizer", "estimator", kRw8, 2, 0},   // the Flow deck requires the Kalman estimator (2)
      {"stabilizer", "controller", kRw8, 1, 0},  // PID
      {"stabilizer", "stop", kRw8, 0, 0},
      {"kalman", "resetEstimation", kRw8, 0, 0},
      {"kalman", "pNAcc_xy", kPersistentFloat, 0.5, 0.5},
      {"kalman", "pNAcc_z", kPersistentFloat, 1.0, 1.0},
      {"commander", "enHighLevel", kRw8, 0, 0},  // deprecated: does nothing
      {"deck", "bcFlow", kRo8, 0, 0},
      {"deck", "bcFlow2", kRo8, 1, 0},
      {"deck", "bcZRanger", kRo8, 0, 0},
      {"deck", "bcZRanger2", kRo8, 1, 0},  // the Flow deck v2 carries the VL53L1
      {"deck", "bcMultiranger", kRo8, 0, 0},
      {"deck", "bcLighthouse4", kRo8, 0, 0},
      {"deck", "bcLoco", kRo8, 0, 0},
      {"motion", "disable", P::kUint8, 0, 0},
      {"motion", "flowStdFixed", kPersistentFloat, 2.0, 2.0},
      {"supervisor", "prefltTimeout", P::kUint16 | P::kExtended, 30000, 30000},
      {"firmware", "revision0", P::kUint32 | P::kReadOnly | P::kCore, 0x2a18fc29, 0},
      {"firmware", "revision1", P::kUint16 | P::kReadOnly | P::kCore, 0x9d12, 0},
      {"firmware", "modified", kRo8, 0, 0},
  };
}

// Misc channel: set by name; the V1 (deprecated) and V2 default-value and extended-type queries.
void Crazyflie::param_misc(const Packet& p) {
  namespace P = crtp::param;
  const int cmd = first_byte(p);
  if (cmd == P::kSetByName) return param_set_by_name(p);
  if (p.data.size() < 3) return;
  const uint16_t id = le<uint16_t>(p.data, 1);
  std::string r = p.data.substr(0, 3);
  const Param* e = id < params_.size() ? &params_[id] : nullptr;
  const bool v2 = cmd == P::kGetDefaultValueV2 || cmd == P::kGetExtendedTypeV2;
  if (cmd == P::kGetDefaultValue || cmd == P::kGetDefaultValueV2) {
    if (!e || (e->type & crtp::ptype::kReadOnly))
      return send(crtp::port::kParam, P::kMiscChannel, r + bytes({crtp::errno_::kNoEnt}), true);
    if (v2) r += static_cast<char>(crtp::errno_::kOk);
    crtp::pack_param_value(r, e->type, e->default_value);
    return send(crtp::port::kParam, P::kMiscChannel, r, true);
  }
  if (cmd == P::kGetExtendedType || cmd == P::kGetExtendedTypeV2) {
    if (!e || !(e->type & crtp::ptype::kExtended))
      return send(crtp::port::kParam, P::kMiscChannel, r + bytes({crtp::errno_::kNoEnt}), true);
    if (v2) r += static_cast<char>(crtp::errno_::kOk);
    r += static_cast<char>(crtp::param::kExtendedPersistent);
    return send(crtp::port::kParam, P::kMiscChannel, r, true);
  }
  // Persistent store/state/clear: not simulated (cflib sends them only when asked to).
}

void Crazyflie::param_port(const Packet& p) {
  namespace P = crtp::param;
  const auto& d = p.data;
  const uint8_t port = crtp::port::kParam;
  if (p.channel == P::kTocChannel) {
    if (first_byte(p) == crtp::toc::kGetInfoV2)
      return send(port, P::kTocChannel, toc_info(params_.size(), toc_crc(false)));
    if (first_byte(p) == crtp::toc::kGetItemV2 && d.size() >= 3) {
      const uint16_t id = le<uint16_t>(d, 1);
      if (id >= params_.size()) return send(port, P::kTocChannel, bytes({crtp::toc::kGetItemV2}));
      const auto& e = params_[id];
      return send(port, P::kTocChannel, crtp::encode_toc_item({id, e.type, e.group, e.name}));
    }
    return;
  }
  if (p.channel == P::kReadChannel && d.size() >= 2) {
    const uint16_t id = le<uint16_t>(d, 0);
    if (id >= params_.size()) return send(port, P::kReadChannel, u16(id) + bytes({crtp::errno_::kNoEnt}), true);
    std::string r = u16(id) + bytes({crtp::errno_::kOk});
    crtp::pack_param_value(r, params_[id].type, params_[id].value);
    return send(port, P::kReadChannel, r, true);
  }
  if (p.channel == P::kWriteChannel && d.size() >= 2) return param_write(p);
  if (p.channel == P::kMiscChannel) return param_misc(p);
}

void Crazyflie::param_write(const Packet& p) {
  // Echoed unchanged; a read-only parameter gets no reply at all.
  const auto& d = p.data;
  const uint16_t id = le<uint16_t>(d, 0);
  if (id >= params_.size())
    return send(crtp::port::kParam, crtp::param::kWriteChannel, u16(id) + bytes({crtp::errno_::kNoEnt}), true);
  auto& e = params_[id];
  if (e.type & crtp::ptype::kReadOnly) return;
  const auto v = crtp::unpack_param_value(std::string_view(d).substr(2), e.type);
  if (!v) return;  // wrong length: the firmware copies what it gets; we ignore it
  e.value = *v;
  if (e.group == "stabilizer" && e.name == "stop" && *v != 0) lock();
  send(crtp::port::kParam, crtp::param::kWriteChannel, d, true);
  update_motors(time_.now());
}

void Crazyflie::param_set_by_name(const Packet& p) {
  const auto& d = p.data;
  const auto g_end = d.find('\0', 1);
  if (g_end == std::string::npos) return;
  const auto n_end = d.find('\0', g_end + 1);
  if (n_end == std::string::npos || n_end + 1 >= d.size()) return;
  const std::string g = d.substr(1, g_end - 1), n = d.substr(g_end + 1, n_end - g_end - 1);
  const uint8_t type = static_cast<uint8_t>(d[n_end + 1]);
  const int i = find_param(g, n);
  uint8_t err = crtp::errno_::kOk;
  if (i < 0) {
    err = crtp::errno_::kNoEnt;
  } else if (params_[static_cast<std::size_t>(i)].type & crtp::ptype::kReadOnly) {
    err = crtp::errno_::kAccess;
  } else if ((params_[static_cast<std::size_t>(i)].type & ~crtp::ptype::kFlags) != type) {
    err = crtp::errno_::kInval;
  } else if (auto v = crtp::unpack_param_value(std::string_view(d).substr(n_end + 2), type)) {
    params_[static_cast<std::size_t>(i)].value = *v;
    update_motors(time_.now());
  } else {
    err = crtp::errno_::kInval;
  }
  send(crtp::port::kParam, crtp::param::kMiscChannel, d.substr(0, n_end + 1) + bytes({err}), true);
}

}  // namespace rig::sim
