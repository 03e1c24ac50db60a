#pragma once
// The daemon's events in the log (logger "rigd"): run starts and ends, points and their verdicts,
// operator commands and who gave them at info; faults at warn (error when a run or point is
// lost); progress steps at debug. The log is the record under systemd, where the console
// reporter is off; on a terminal both run (console on stdout, log on stderr).
// Threading: I/O thread (an EventBus listener); the logger queues, it does not block.

#include "rig/daemon/event_bus.hpp"

namespace rig::daemon {

void log_event(const Event& e);

}  // namespace rig::daemon
