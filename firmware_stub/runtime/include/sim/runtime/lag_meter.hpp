#pragma once
// How far behind its own schedule a simulated device emitted (docs/architecture.md §3.1). Every
// sample is computed for its own device timestamp, so a late simulator sends correct data late;
// but beyond kBehindS no real device would hold a sample (the kit's 16 kB UART buffer drains in
// 0.18 s at 921 600 baud; NatNet and the Crazyflie send within milliseconds), so the host's
// arrival times, and the clock alignment rigd fits to them, no longer describe a real bench.
// Such samples are counted as "behind"; rig-sim reports the counts (control `status`, READY,
// truth.jsonl) and rigd marks a point recorded while they grew invalid ("simulator fell behind").
// Threading: the I/O thread that emits.

#include <algorithm>
#include <cstdint>

#include <nlohmann/json.hpp>

namespace rig::sim {

class LagMeter {
 public:
  static constexpr double kBehindS = 0.2;

  /// One emission, `late_s` after the instant its device would have sent it.
  void record(double late_s) {
    ++samples_;
    max_s_ = std::max(max_s_, late_s);
    if (late_s > kBehindS) ++behind_;
  }
  uint64_t behind() const { return behind_; }
  nlohmann::json to_json() const { return {{"samples", samples_}, {"behind", behind_}, {"max_late_ms", max_s_ * 1e3}}; }

 private:
  uint64_t samples_ = 0, behind_ = 0;
  double max_s_ = 0;
};

}  // namespace rig::sim
