#pragma once
// rigd's logging, on spdlog. One set of sinks serves every logger: stderr, or the journal when
// stderr is connected to it (rigd under systemd: $JOURNAL_STREAM names stderr's device and inode),
// plus an optional rotating file. Loggers are named per concern (kLoggers): "rigd" for the
// daemon, "access" for API requests, one per device for its I/O tracing.
//
// Levels: a spec as in SPDLOG_LEVEL, "LEVEL" or "LEVEL,NAME=LEVEL,…" with LEVEL one of trace,
// debug, info, warn, error, critical, off; the first bare LEVEL sets every logger.
//
// Messages pass through one queue to one logging thread (spdlog's async logger), so the I/O
// thread never blocks on a slow terminal, pipe or disk; when the queue is full the oldest
// messages are dropped (dropped() counts them) rather than stall the rig.
// Threading: setup() and shutdown() from main only, before and after the other threads; get()
// and the loggers from any thread.

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

#include <spdlog/spdlog.h>

#include "rig/core/result.hpp"

namespace rig::log {

/// Every logger rigd has; a level spec may name only these.
inline constexpr const char* kLoggers[] = {"rigd", "access", "stand", "kit", "mocap", "crazyflie", "sim", "jobs", "calibration"};

enum class Target { kAuto, kStderr, kJournal };

struct Options {
  std::string levels;  ///< a level spec (see above); empty: $SPDLOG_LEVEL, else "info"
  std::string file;             ///< a rotating log file (10 MiB × 5) as well; empty: none
  Target target = Target::kAuto;
  std::string ident = "rigd";  ///< the journal's SYSLOG_IDENTIFIER
};

/// Checks a level spec: the error names the bad part ("'verbose' is not a level (…)").
Status check_levels(const std::string& spec);

/// Makes the sinks and every logger in kLoggers. Errors: a bad level spec, a log file that
/// cannot be opened (named). Without setup(), get() logs to stderr at info (tests, tools).
Status setup(const Options& o);

/// The named logger (made on first use with the shared sinks when it is not in kLoggers).
std::shared_ptr<spdlog::logger> get(const std::string& name);

/// True when stderr is the journal's stream ($JOURNAL_STREAM matches fd 2).
bool stderr_is_journal();

/// Where messages went: "journal", "stderr", plus ", file PATH".
std::string describe();

/// Messages dropped because the queue was full, since setup().
std::size_t dropped();

/// Flushes and stops the logging thread.
void shutdown();

/// "3c 49 64 …" of at most `max` bytes, then " … (N bytes)" when longer. For trace lines.
std::string hex(std::string_view bytes, std::size_t max = 64);

/// Logs "<dir> N B: hex" on `logger` at trace, only when trace is on for it (cheap otherwise).
void trace_bytes(spdlog::logger& logger, const char* dir, std::string_view bytes);

}  // namespace rig::log
