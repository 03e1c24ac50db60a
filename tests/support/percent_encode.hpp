#pragma once
// Test support: percent-encoding (RFC 3986) of everything but letters, digits, "-_.~" and the
// characters in `keep` (e.g. "/" for a whole path).
#include <cctype>
#include <string>
#include <string_view>

namespace rig::test {

inline std::string percent_encode(std::string_view s, std::string_view keep = "") {
  static const char* kHex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~' ||
        keep.find(static_cast<char>(c)) != keep.npos) {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

}  // namespace rig::test
