#pragma once
// One sweep at a time: plans it against the bench, opens (or resumes) its run, and runs its
// points in the plan's order: the changeover (simulated operator, or a prompt the operator
// confirms), the point's set-up (kit window for the height, move to the start, supervisor check,
// motors, settling), the recording (static lead, the legs), the checks that fail a point with its
// device and reason, the analysis on a worker, and the commit. Faults follow the sweep's on_fault
// (skip, pause, abort); every step is an event.
//
// Threading: I/O thread only; the analysis and the simulator's control socket run on the worker
// pool and resume here. Nothing blocks the I/O thread.
// Errors: commands return kRejected ("not now", HTTP 409) or kInvalidArgument (400); a point's
// failure is stored with its reason and reported as events, never thrown.

#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>
#include <nlohmann/json.hpp>

#include "rig/daemon/counters.hpp"
#include "rig/daemon/device_set.hpp"
#include "rig/daemon/event_bus.hpp"
#include "rig/daemon/loop_monitor.hpp"
#include "rig/daemon/sim_launcher.hpp"
#include "rig/storage/run_writer.hpp"
#include "rig/sweep/sweep.hpp"

namespace rig::daemon {

struct SubmitOptions {
  bool resume = false;
  /// Simulated bench: changeovers are done by the simulated operator (no prompt). False: the
  /// operator is prompted (API, rigctl, web page) and, once they confirm, the simulator's hands
  /// perform the change. A real bench always prompts.
  bool sim_operator = true;
  std::string who = "rigd";
  /// Someone can resume a paused run (the API is up). False: on_fault pause stops the run instead
  /// (resumable with rigd --resume).
  bool controllable = true;
};

class SweepRunner {
 public:
  SweepRunner(boost::asio::io_context& io, const sweep::Bench& bench, DeviceSet& devices, storage::RunWriter& store,
              EventBus& bus, DaemonCounters& counters, LoopMonitor& loop, SimLauncher* sim);
  ~SweepRunner();

  /// Plans and starts a sweep; `done` gets {"run", "resumed", "points", "already_done",
  /// "duration_s"} once the run row exists, or kRejected (a sweep is running) / kInvalidArgument
  /// (the plan's problems). The sweep then runs on its own; on_run_end reports its exit code.
  void submit(sweep::Sweep sw, SubmitOptions opt, std::function<void(Result<nlohmann::json>)> done);
  /// Validation and dry run against the rig's current set-up: the plan as JSON. Pure.
  nlohmann::json dry_run(const sweep::Sweep& sw) const;

  Status pause(const std::string& who);
  Status resume(const std::string& who);
  Status abort(const std::string& who);
  /// Answers the operator prompt (a changeover). kRejected when nothing is waiting.
  Status confirm(const std::string& who);
  /// Ends the sweep at its next step and wakes whatever it waits for (abort, e-stop, shutdown).
  void stop();

  bool running() const { return running_; }
  /// The calibration record later runs apply (docs/calibration.md); nullopt: none. A running
  /// run keeps the one it started with; a calibration sweep applies none.
  void set_calibration(std::optional<nlohmann::json> record) { calibration_ = std::move(record); }
  const std::optional<nlohmann::json>& calibration() const { return calibration_; }
  /// {"state", "surface", "height_m", "run": {id, sweep, points, current, done, failed, invalid, prompt, …}}
  nlohmann::json status() const;

  /// Called on the I/O thread when a run ends: exit code 0 pass, 1 marginal, failed or invalid
  /// points, 2 error.
  std::function<void(int64_t run, int exit_code)> on_run_end;

 private:
  struct Run;
  struct Recorded;
  boost::asio::awaitable<void> run_sweep(std::shared_ptr<Run> run);
  void ended_by_exception(const std::shared_ptr<Run>& run, std::exception_ptr e);
  boost::asio::awaitable<bool> start_run(Run& r);
  boost::asio::awaitable<bool> run_position(Run& r, std::size_t i, std::size_t& next_changeover);
  boost::asio::awaitable<Status> changeover(Run& run, const sweep::Changeover& c, const sweep::PointSpec& p);
  boost::asio::awaitable<Status> sim_hands(const sweep::PointSpec& p);
  boost::asio::awaitable<nlohmann::json> sim_lag();
  boost::asio::awaitable<Status> run_point(Run& run, const sweep::PointSpec& p, analysis::PointRecording& rec);
  boost::asio::awaitable<Status> set_up_point(Run& run, const sweep::PointSpec& p, analysis::PointRecording& rec);
  boost::asio::awaitable<Status> record_point(Run& run, const sweep::PointSpec& p, analysis::PointRecording& rec,
                                              Recorded& out);
  Status check_point(const analysis::PointRecording& rec, const Recorded& r);
  boost::asio::awaitable<Status> commit(Run& r, const sweep::PointSpec& p, const std::string& status,
                                        const std::string& reason, std::shared_ptr<const analysis::PointAnalysis> a);
  boost::asio::awaitable<bool> point_failed(Run& r, const sweep::PointSpec& p, const Status& s);
  boost::asio::awaitable<bool> point_done(Run& r, const sweep::PointSpec& p, analysis::PointRecording& rec,
                                          double t_point);
  void finish(Run& r, const std::string& status);
  boost::asio::awaitable<void> wait_for_wake();
  devices::KitSettings kit_settings(const sweep::Sweep& sw, double height_m) const;
  double eta_s(const Run& r) const;

  boost::asio::io_context& io_;
  const sweep::Bench& bench_;
  DeviceSet& dev_;
  storage::RunWriter& store_;
  EventBus& bus_;
  DaemonCounters& counters_;
  LoopMonitor& loop_;
  SimLauncher* sim_;
  boost::asio::thread_pool workers_{1};

  std::shared_ptr<Run> run_;  ///< the current or last run
  bool running_ = false, abort_ = false, paused_ = false;
  std::string state_ = "idle";  ///< idle, starting, running, paused, waiting_for_operator
  std::string surface_ = "table";
  double height_ = 0.56;
  std::optional<std::string> confirmed_by_;
  double waited_s_ = 0;  ///< motion and settling of the current point (not daemon overhead)
  std::unique_ptr<boost::asio::steady_timer> wake_;
  std::optional<nlohmann::json> calibration_;
};

}  // namespace rig::daemon
