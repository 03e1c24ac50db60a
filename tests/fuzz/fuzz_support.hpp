#pragma once
// Helpers shared by the fuzz harnesses (libFuzzer's LLVMFuzzerTestOneInput entry points, built
// with clang for scripts/fuzz and with the project's compiler for the replay tests).
//
// An invariant that fails calls FUZZ_CHECK's handler: it prints what broke and aborts, which
// libFuzzer reports as a crash with the input saved, and the replay test as a failed run.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

namespace rig::fuzz {

[[noreturn]] inline void check_failed(const char* what, const char* file, int line) {
  std::fprintf(stderr, "fuzz invariant broken at %s:%d: %s\n", file, line, what);
  std::abort();
}

/// The input split into chunks whose lengths come from the input itself (a stream decoder must
/// give the same items however its bytes arrive): the first byte seeds the chunk lengths.
inline std::vector<std::string_view> chunks(std::string_view in) {
  std::vector<std::string_view> out;
  if (in.empty()) return out;
  uint32_t state = static_cast<uint8_t>(in[0]) * 2654435761u + 1;
  for (std::size_t pos = 0; pos < in.size();) {
    state = state * 1103515245u + 12345u;
    const std::size_t n = 1 + (state >> 16) % 64;
    out.push_back(in.substr(pos, n));
    pos += n;
  }
  return out;
}

/// The input's lines (split at '\n', a trailing '\r' kept: the codecs decide about it).
inline std::vector<std::string_view> lines(std::string_view in) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= in.size(); ++i) {
    if (i == in.size() || in[i] == '\n') {
      out.push_back(in.substr(start, i - start));
      start = i + 1;
    }
  }
  return out;
}

inline std::string_view as_view(const uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace rig::fuzz

#define FUZZ_CHECK(cond) ((cond) ? (void)0 : ::rig::fuzz::check_failed(#cond, __FILE__, __LINE__))
