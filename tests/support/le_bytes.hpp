#pragma once
// Tests: a little-endian field of a datagram, REQUIREd to lie inside it.
#include <catch2/catch.hpp>

#include <cstring>
#include <string>

namespace rig::test {

template <class T>
T le_at(const std::string& d, std::size_t off) {
  T v{};
  REQUIRE(off + sizeof(T) <= d.size());
  std::memcpy(&v, d.data() + off, sizeof(T));
  return v;
}

}  // namespace rig::test
