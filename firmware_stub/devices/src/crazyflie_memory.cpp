// The simulated Crazyflie's memory port (protocols/docs/crtp-notes.md §8): the six memories a
// Crazyflie 2.1 with one Flow deck v2 lists (firmware 2026.08 order), their info, and reads of
// the two cflib parses: the deck's one-wire memory (read during connect, before the param TOC)
// and the EEPROM's config block. Other reads and all writes answer EIO.
#include <algorithm>
#include <array>

#include "crazyflie_bytes.hpp"
#include "sim/devices/crazyflie_device.hpp"

namespace rig::sim {
namespace crtp = protocols::crtp;
using crtp::Packet;
using namespace cfbytes;
namespace M = crtp::mem;

namespace {
struct Memory {
  uint8_t type;
  uint32_t size;
  std::array<uint8_t, M::kSerialSize> serial;
};
// The Flow deck's 1-wire ROM id (family code 0x2D, a DS28E05): the real deck's id is its own.
constexpr std::array<uint8_t, 8> kOneWireSerial = {0x2D, 0x42, 0x17, 0xC3, 0x0E, 0x00, 0x00, 0x5A};
const std::array<Memory, 6> kMemories = {{{M::kTypeEeprom, 0x1FFF, {}},
                                          {M::kTypeTrajectory, 0x1000, {}},
                                          {M::kTypeTester, 0x1000, {}},
                                          {M::kTypeOneWire, 112, kOneWireSerial},
                                          {M::kTypeDeckMemory, 0x50000000, {}},
                                          {M::kTypeDeckCtrlDfu, 0x18000, {}}}};

std::string with_crc(std::string s) {
  s += static_cast<char>(crc32(s) & 0xFF);
  return s;
}

// deck_memory_format.md: header 0xEB, usedPins u32, VID, PID, crc; then TLV version 0, length,
// elements (1 board name, 2 revision), crc. VID 0xBC / PID 0x0F is the Flow deck v2.
std::string one_wire_image() {
  std::string img = with_crc(bytes({0xEB, 0, 0, 0, 0, 0xBC, 0x0F}));
  std::string tlv = bytes({1, 7}) + "bcFlow2" + bytes({2, 1}) + "C";
  img += with_crc(bytes({0, static_cast<uint8_t>(tlv.size())}) + tlv);
  img.resize(112, '\xFF');
  return img;
}

// configblockeeprom.c: magic "0xBC", version 1, channel 80, 2 Mbit/s, trims 0, address
// 0xE7E7E7E7E7, checksum = sum of the bytes before it.
std::string eeprom_image() {
  std::string img = "0xBC" + bytes({1, 80, 2}) + std::string(8, '\0') + bytes({0xE7, 0xE7, 0xE7, 0xE7, 0xE7});
  uint8_t sum = 0;
  for (char c : img) sum = static_cast<uint8_t>(sum + static_cast<uint8_t>(c));
  img += static_cast<char>(sum);
  img.resize(0x1FFF, '\xFF');
  return img;
}
}  // namespace

void Crazyflie::mem_port(const Packet& p) {
  const auto& d = p.data;
  if (p.channel == M::kInfoChannel) {
    if (first_byte(p) == M::kGetNumber)
      return send(crtp::port::kMem, M::kInfoChannel, bytes({M::kGetNumber, static_cast<uint8_t>(kMemories.size())}));
    if (first_byte(p) == M::kGetInfo && d.size() >= 2) {
      const auto id = static_cast<uint8_t>(d[1]);
      if (id >= kMemories.size()) return;  // the firmware answers nothing for an unknown id
      const Memory& m = kMemories[id];
      std::string r = bytes({M::kGetInfo, id, m.type});
      r.append(reinterpret_cast<const char*>(&m.size), 4);
      r.append(m.serial.begin(), m.serial.end());
      return send(crtp::port::kMem, M::kInfoChannel, r);
    }
    return;
  }
  if ((p.channel != M::kReadChannel && p.channel != M::kWriteChannel) || d.size() < 5) return;
  const auto id = static_cast<uint8_t>(d[0]);
  const uint32_t addr = le<uint32_t>(d, 1);
  std::string r = d.substr(0, 5);
  if (p.channel == M::kWriteChannel) return send(crtp::port::kMem, M::kWriteChannel, r + bytes({M::kReadError}));
  const std::size_t len = d.size() > 5 ? static_cast<uint8_t>(d[5]) : 0;
  const std::string img = id < kMemories.size() && kMemories[id].type == M::kTypeOneWire  ? one_wire_image()
                          : id < kMemories.size() && kMemories[id].type == M::kTypeEeprom ? eeprom_image()
                                                                                          : std::string();
  if (img.empty() || addr + len > img.size() || len > crtp::kMaxPayload - 6)
    return send(crtp::port::kMem, M::kReadChannel, r + bytes({M::kReadError}));
  send(crtp::port::kMem, M::kReadChannel, r + bytes({0}) + img.substr(addr, len));
}

}  // namespace rig::sim
