#pragma once
// Little-endian field access for the simulated Crazyflie's packet handlers (one TU each).
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <string>

#include "protocols/crtp.hpp"

namespace rig::sim::cfbytes {
using protocols::crtp::Packet;

template <class T>
inline T le(const std::string& d, std::size_t off) {
  T v{};
  if (off + sizeof(T) <= d.size()) std::memcpy(&v, d.data() + off, sizeof(T));
  return v;
}
inline std::string u16(uint16_t v) {
  return std::string{static_cast<char>(v & 0xff), static_cast<char>(v >> 8)};
}
inline std::string bytes(std::initializer_list<uint8_t> b) {
  std::string s;
  for (uint8_t c : b) s += static_cast<char>(c);
  return s;
}
/// The command byte of a request; -1 when the packet is empty.
inline int first_byte(const Packet& p) {
  return p.data.empty() ? -1 : static_cast<uint8_t>(p.data[0]);
}
/// A TOC info V2 reply: command, count, CRC, then any port-specific bytes.
inline std::string toc_info(std::size_t count, uint32_t crc) {
  std::string r(1, static_cast<char>(protocols::crtp::toc::kGetInfoV2));
  r += u16(static_cast<uint16_t>(count));
  r.append(reinterpret_cast<const char*>(&crc), 4);
  return r;
}

inline uint32_t crc32(const std::string& s) {
  uint32_t c = 0xFFFFFFFF;
  for (unsigned char b : s) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}
}  // namespace rig::sim::cfbytes
