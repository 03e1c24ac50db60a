#pragma once
// This process's resource use as Prometheus' process_* series define them (Linux /proc and
// getrusage): CPU seconds, resident and virtual memory, open and maximum file descriptors, and the
// start time. Cheap reads (a few small /proc files); fields that cannot be read are 0. Thread-safe.

#include <cstdint>

namespace rig {

struct ProcessStats {
  double cpu_seconds = 0;              ///< user + system
  uint64_t resident_bytes = 0;         ///< VmRSS
  uint64_t virtual_bytes = 0;          ///< VmSize
  uint64_t open_fds = 0, max_fds = 0;  ///< entries in /proc/self/fd; RLIMIT_NOFILE soft limit
  double start_time_s = 0;             ///< Unix time the process started
};

ProcessStats process_stats();

}  // namespace rig
