#pragma once
// Elevated scheduling for the threads that must keep real time (docs/architecture.md §1.7):
// rigd's I/O thread and rig-sim's I/O and synthesis threads. A busy lab PC runs builds and
// browsers at the same priority; without this, a stall of the I/O thread longer than the kernel's
// tty buffering (about 50 ms at the demo's kit data rate on a USB-serial adapter) loses kit data.
//
// Policy: SCHED_FIFO (default) or SCHED_RR at a fixed priority (kDefaultPriority, below the
// kernel's threaded interrupts at 50), with SCHED_RESET_ON_FORK so children (rig-sim, a shell)
// never inherit it. Where that is not permitted (no CAP_SYS_NICE, RLIMIT_RTPRIO 0) the thread
// falls back to nice kFallbackNice, and where that is refused too it stays at normal priority;
// the outcome says which it got, for one log line. The kernel's RT throttling (95 % by default)
// still leaves the rest of the machine some time if an elevated thread ever spins.
//
// Threading: applies to the calling thread only. Errors: never fails; the outcome says why.

#include <string>
#include <string_view>

#include "rig/core/result.hpp"

namespace rig {

enum class SchedPolicy { kOff, kFifo, kRr };

struct SchedRequest {
  static constexpr int kDefaultPriority = 10;
  static constexpr int kFallbackNice = -10;
  SchedPolicy policy = SchedPolicy::kFifo;
  int priority = kDefaultPriority;  ///< 1–99 for FIFO/RR
  /// "fifo", "rr" or "off", optionally ":PRIORITY" ("fifo:20"); the spelling --sched and benches use.
  std::string to_string() const;
};

/// Parses "fifo", "rr", "off", "fifo:20"; an error names what is wrong.
Result<SchedRequest> parse_sched(std::string_view text);

/// The request in effect: `flag` (--sched) if given, else the environment's RIG_SCHED (an
/// operator's or the test suite's switch, e.g. RIG_SCHED=off), else `configured` (the bench's).
/// An error names which of them is malformed.
Result<SchedRequest> resolve_sched(const std::string* flag, const SchedRequest& configured);

struct SchedOutcome {
  bool realtime = false;  ///< SCHED_FIFO/RR granted
  int nice = 0;           ///< the thread's nice value when not realtime
  std::string summary;    ///< e.g. "SCHED_FIFO priority 10", "nice -10 (SCHED_FIFO not permitted: …)"
};

/// Asks for `req` for the calling thread; `offset` lowers the priority (a helper thread below its
/// I/O thread). Off: leaves the thread as it is.
SchedOutcome elevate_this_thread(const SchedRequest& req, int offset = 0);

}  // namespace rig
