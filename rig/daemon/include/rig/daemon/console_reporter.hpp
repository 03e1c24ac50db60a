#pragma once
// rigd's console: the lines a technician (or a nightly job's log) reads, printed from the
// daemon's events, so the console says what the API and the page say: progress, results, faults
// met during a point and the paper-style table when a run ends, all to `out` (stdout). Stops and
// run-level errors are the log's (event_log.hpp, on stderr or the journal). rigd turns it off when
// stdout is the journal (under systemd the log is the record).
//
// Threading: I/O thread (an EventBus listener). Output is flushed per line.

#include <cstdio>
#include <string>

#include "rig/daemon/event_bus.hpp"

namespace rig::daemon {

class ConsoleReporter {
 public:
  /// `db_path` is named when a run ends ("results in …").
  ConsoleReporter(std::FILE* out, std::string db_path) : out_(out), db_path_(std::move(db_path)) {}
  void on_event(const Event& e);

  /// The paper's table: MSE per method (rows) and surface (columns), from storage::run_summary.
  static void print_table(std::FILE* out, const nlohmann::json& summary);

 private:
  void on_state(const nlohmann::json& d);
  void on_point(const nlohmann::json& d);
  void on_fault(const nlohmann::json& d);
  std::FILE* out_;
  std::string db_path_;
};

}  // namespace rig::daemon
