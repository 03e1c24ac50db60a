#pragma once
// The rig daemon: a small facade over its parts, which the REST API and rigd's command line use.
//   DeviceSet      the drivers: bring-up, recovery, recording streams, clocks, status
//   SweepRunner    one sweep at a time: plan, changeovers, points, analysis, commit
//   ManualControl  the lease, jog and motor test
//   EventBus       every event: listeners (SSE, console), the ring of the last 256, the audit log
//   RunWriter      the rows, as jobs for the storage writer thread
//
// Threading: every member runs on the one io_context thread; callbacks are invoked there. SQLite
// is written through the storage writer thread. Nothing here blocks.
//
// Errors: commands return Status/Result with the codes of rig/core/result.hpp; for the API,
// kRejected means "not now" (busy, nothing waiting, bad lease: HTTP 409), kInvalidArgument a bad
// request (400). A sweep's device faults are handled by its on_fault policy and reported as
// events, never thrown.

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <nlohmann/json.hpp>

#include "rig/daemon/counters.hpp"
#include "rig/daemon/device_set.hpp"
#include "rig/daemon/event_bus.hpp"
#include "rig/daemon/loop_monitor.hpp"
#include "rig/daemon/manual_control.hpp"
#include "rig/daemon/sim_launcher.hpp"
#include "rig/daemon/sweep_runner.hpp"
#include "rig/storage/run_writer.hpp"
#include "rig/sweep/sweep.hpp"

namespace rig::daemon {

class Daemon {
 public:
  Daemon(boost::asio::io_context& io, sweep::Bench bench, Endpoints ep, storage::Writer& writer, SimLauncher* sim);
  ~Daemon();

  /// Connects, homes and configures every device (in the background); status shows progress.
  void bring_up() { devices_.bring_up(); }

  /// See SweepRunner::submit; also kRejected while the stand is leased for manual control.
  void submit(sweep::Sweep sw, SubmitOptions opt, std::function<void(Result<nlohmann::json>)> done);
  nlohmann::json dry_run(const sweep::Sweep& sw) const { return runner_.dry_run(sw); }
  Status pause(const std::string& who) { return runner_.pause(who); }
  Status resume(const std::string& who) { return runner_.resume(who); }
  Status abort(const std::string& who);
  /// Motors off through the drone's supervisor lock, stand in feed hold, sweep aborted. Acts
  /// within one loop turn; always succeeds (it is also valid when idle).
  Status estop(const std::string& who);
  Status confirm(const std::string& who) { return runner_.confirm(who); }

  Result<nlohmann::json> take_lease(const std::string& who, double seconds) { return manual_.take_lease(who, seconds); }
  Status release_lease(const std::string& lease);
  void jog(const std::string& lease, double x_mm, double feed_mm_min, std::function<void(Status)> done) {
    manual_.jog(lease, x_mm, feed_mm_min, std::move(done));
  }
  Status motor_test(const std::string& lease, double thrust, double seconds) {
    return manual_.motor_test(lease, thrust, seconds);
  }

  nlohmann::json status() const;
  /// The calibration record later runs apply (see SweepRunner::set_calibration).
  void set_calibration(std::optional<nlohmann::json> record) { runner_.set_calibration(std::move(record)); }
  /// What the I/O thread got from elevate_this_thread (shown in status).
  void set_scheduling(std::string summary) { scheduling_ = std::move(summary); }
  bool busy() const { return runner_.running(); }
  /// Why the rig cannot take a sweep now (one runs, the stand is leased), or nullopt when free.
  std::optional<std::string> busy_why() const;
  const sweep::Bench& bench() const { return bench_; }
  const DaemonCounters& counters() const { return counters_; }
  const LoopMonitor& loop_monitor() const { return loop_; }
  storage::Writer& writer() { return writer_; }

  /// An event from outside the daemon's parts (the job runner's "job" events): to the listeners
  /// and the ring, not the run's audit log.
  void emit(const std::string& kind, const nlohmann::json& data, const std::string& who) {
    bus_.emit(kind, data, who, false);
  }

  using Listener = EventBus::Listener;
  int subscribe(Listener l) { return bus_.subscribe(std::move(l)); }
  void unsubscribe(int id) { bus_.unsubscribe(id); }
  /// The last events (for an SSE client that reconnects with Last-Event-ID).
  const std::deque<Event>& recent_events() const { return bus_.recent(); }

  /// Called on the I/O thread when a run ends: exit code 0 pass, 1 marginal, failed or invalid
  /// points, 2 error.
  std::function<void(int64_t run, int exit_code)> on_run_end;
  /// Called on the I/O thread when a lease is released (the rig may be free for a waiting job).
  std::function<void()> on_lease_released;

  /// Stops whatever runs (feed hold, motors off) and closes the devices; `done` when quiet.
  void shutdown(std::function<void()> done);

 private:
  void stop_now(const char* why);

  const sweep::Bench bench_;
  storage::Writer& writer_;
  DaemonCounters counters_;
  LoopMonitor loop_;
  storage::RunWriter store_;
  EventBus bus_;
  DeviceSet devices_;
  SweepRunner runner_;
  ManualControl manual_;
  std::function<void()> after_run_;  ///< shutdown's continuation, once the sweep has ended
  std::string scheduling_ = "not set";
};

}  // namespace rig::daemon
