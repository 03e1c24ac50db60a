#pragma once
// Seconds as doubles at the edges, chrono inside: conversions used by the drivers' timers.
#include <chrono>

namespace rig {
inline std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}
inline double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace rig
