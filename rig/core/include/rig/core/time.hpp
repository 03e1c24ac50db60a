#pragma once
// Seconds as doubles at the edges, chrono inside: conversions used by the drivers' timers.
#include <chrono>
#include <ctime>
#include <optional>
#include <string>

namespace rig {
inline std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}
inline double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
/// An instant as ISO 8601 UTC to the second ("2026-12-15T20:41:24Z"), for stored rows.
inline std::string iso_utc(std::chrono::sys_seconds at) {
  const std::time_t t = std::chrono::system_clock::to_time_t(at);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}
inline std::string iso_utc_now() {
  return iso_utc(std::chrono::floor<std::chrono::seconds>(std::chrono::system_clock::now()));
}
/// "YYYY-MM-DDTHH:MM:SSZ" (exactly the form iso_utc writes) back to an instant; nullopt otherwise.
inline std::optional<std::chrono::sys_seconds> parse_iso_utc(const std::string& s) {
  std::tm tm{};
  const char* end = strptime(s.c_str(), "%Y-%m-%dT%H:%M:%SZ", &tm);
  if (!end || *end != '\0' || s.size() != 20) return std::nullopt;
  return std::chrono::sys_seconds(std::chrono::seconds(timegm(&tm)));
}
}  // namespace rig
