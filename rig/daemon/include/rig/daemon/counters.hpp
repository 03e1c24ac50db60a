#pragma once
// Counters for /metrics, kept by the daemon's parts on the I/O thread (monotonic unless noted).

#include <cstdint>

namespace rig::daemon {

struct DaemonCounters {
  uint64_t pulses = 0, mocap_samples = 0, telemetry_samples = 0;
  uint64_t points_done = 0, points_failed = 0, points_invalid = 0, runs_started = 0, estops = 0;
  double last_pair_rate = 0;  ///< pulse pairs/s of the last point (gauge)
};

}  // namespace rig::daemon
