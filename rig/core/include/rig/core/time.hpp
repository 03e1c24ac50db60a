#pragma once
// Seconds as doubles at the edges, chrono inside: conversions used by the drivers' timers.
#include <chrono>
#include <ctime>
#include <string>

namespace rig {
inline std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}
inline double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
/// Wall-clock now as ISO 8601 UTC to the second ("2026-12-15T20:41:24Z"), for stored rows.
inline std::string iso_utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}
}  // namespace rig
