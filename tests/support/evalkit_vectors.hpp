#pragma once
// Test helper: protocols/vectors/evalkit_v1.txt as (kind, text) pairs, comments skipped.
#include <catch2/catch.hpp>

#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace rig::test {

inline std::vector<std::pair<std::string, std::string>> evalkit_vectors() {
  std::ifstream in(std::string(RIG_SOURCE_DIR) + "/protocols/vectors/evalkit_v1.txt");
  REQUIRE(in);
  std::vector<std::pair<std::string, std::string>> v;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto sp = line.find(' ');
    v.emplace_back(line.substr(0, sp), line.substr(sp + 1));
  }
  return v;
}

}  // namespace rig::test
