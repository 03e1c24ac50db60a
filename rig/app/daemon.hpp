#pragma once
// The rig daemon's core: the bench's drivers, the sweep runner, operator prompts, the manual
// lease (jog, motor test) and the event stream. The REST API (http_api) and rigd's command line
// are thin layers over this class.
//
// Threading: every member runs on the one io_context thread; callbacks are invoked there. SQLite
// is written through the storage writer thread (jobs). Nothing here blocks.
//
// Errors: commands return Status/Result with the codes of rig/core/result.hpp; for the API,
// kRejected means "not now" (busy, nothing waiting, bad lease: HTTP 409), kInvalidArgument a bad
// request (400). A sweep's device faults are handled by its on_fault policy and reported as
// events, never thrown.

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include "point_analysis.hpp"
#include "rig/devices/crtp_drone.hpp"
#include "rig/devices/grbl_linear_stage.hpp"
#include "rig/devices/natnet_mocap_source.hpp"
#include "rig/devices/redswallow_kit.hpp"
#include "rig/storage/store.hpp"
#include "rig/sweep/sweep.hpp"
#include "rig/timesync/clock_fit.hpp"
#include "run_store.hpp"
#include "sim_launcher.hpp"

namespace rig::app {

/// Where the devices are, after resolving ports and "sim:" endpoints.
struct Endpoints {
  std::string stand, kit, mocap, drone;  ///< paths; host:port for UDP
};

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

struct Event {
  uint64_t id = 0;
  std::string at;    ///< ISO 8601 UTC
  std::string kind;  ///< state, progress, point, prompt, operator, fault, command
  nlohmann::json data;
  nlohmann::json to_json() const { return {{"id", id}, {"at", at}, {"kind", kind}, {"data", data}}; }
};

/// Counters for /metrics (monotonic unless noted).
struct DaemonCounters {
  uint64_t pulses = 0, mocap_samples = 0, telemetry_samples = 0;
  uint64_t points_done = 0, points_failed = 0, runs_started = 0, estops = 0;
  double last_pair_rate = 0;  ///< pulse pairs/s of the last point (gauge)
};

class Daemon {
 public:
  Daemon(boost::asio::io_context& io, sweep::Bench bench, Endpoints ep, storage::Writer& writer, SimLauncher* sim);
  ~Daemon();

  /// Connects, homes and configures every device (in the background); status shows progress.
  void bring_up();

  /// Plans and starts a sweep. `done` gets {"run": id, "resumed": …, "points": n} once the run
  /// row exists, or an error: kRejected (a sweep is running), kInvalidArgument (the plan names
  /// the problems). The sweep then runs on its own; `on_run_end` reports its exit code.
  void submit(sweep::Sweep sw, SubmitOptions opt, std::function<void(Result<nlohmann::json>)> done);
  /// Validation and dry run: the plan as JSON (problems, duration, changeovers). Pure.
  nlohmann::json dry_run(const sweep::Sweep& sw) const;

  Status pause(const std::string& who);
  Status resume(const std::string& who);
  Status abort(const std::string& who);
  /// Motors off through the drone's supervisor lock, stand in feed hold, sweep aborted. Acts
  /// within one loop turn; always succeeds (it is also valid when idle).
  Status estop(const std::string& who);
  /// Answers the operator prompt (a changeover). kRejected when nothing is waiting.
  Status confirm(const std::string& who);

  /// Manual control: one lease at a time, only while no sweep runs; expires after `seconds`.
  Result<nlohmann::json> take_lease(const std::string& who, double seconds);
  Status release_lease(const std::string& lease);
  /// Jog the stand to x_mm (soft limits checked) at feed mm/min, under the lease.
  void jog(const std::string& lease, double x_mm, double feed_mm_min, std::function<void(Status)> done);
  /// Spin the motors at `thrust` (≤ the bench's max) for `seconds` (≤ 10), under the lease.
  Status motor_test(const std::string& lease, double thrust, double seconds);

  nlohmann::json status() const;
  bool busy() const { return running_; }
  const sweep::Bench& bench() const { return bench_; }
  const DaemonCounters& counters() const { return counters_; }
  storage::Writer& writer() { return writer_; }

  using Listener = std::function<void(const Event&)>;
  int subscribe(Listener l);
  void unsubscribe(int id);
  /// The last events (for an SSE client that reconnects with Last-Event-ID).
  const std::deque<Event>& recent_events() const { return recent_; }

  /// Called on the I/O thread when a run ends: exit code 0 pass, 1 marginal/failed points, 2 error.
  std::function<void(int64_t run, int exit_code)> on_run_end;

  /// Stops whatever runs (feed hold, motors off) and closes the devices; `done` when quiet.
  void shutdown(std::function<void()> done);

 private:
  struct Run;
  boost::asio::awaitable<Status> bring_up_devices();
  boost::asio::awaitable<Status> drone_telemetry();
  boost::asio::awaitable<void> run_sweep(std::shared_ptr<Run> run);
  boost::asio::awaitable<Status> run_point(Run& run, const sweep::PointSpec& p, PointRecording& rec);
  boost::asio::awaitable<Status> changeover(Run& run, const sweep::Changeover& c, const sweep::PointSpec& p);
  boost::asio::awaitable<void> recover_devices(Run& run);
  boost::asio::awaitable<Status> retry(std::string device, std::function<void(std::function<void(Status)>)> connect);
  boost::asio::awaitable<void> wait_for_wake();
  devices::KitSettings kit_settings(const sweep::Sweep& sw, double height_m) const;
  void stop_now(const char* why);
  void emit(const std::string& kind, const nlohmann::json& data, const std::string& who = "rigd", bool store = true);
  bool lease_ok(const std::string& lease) const;
  /// Runs `f` on the I/O thread once every write queued so far is committed.
  void after_writes(std::function<void()> f);
  double eta_s(const Run& r) const;

  boost::asio::io_context& io_;
  sweep::Bench bench_;
  Endpoints ep_;
  storage::Writer& writer_;
  SimLauncher* sim_;
  std::unique_ptr<devices::GrblLinearStage> stand_;
  std::unique_ptr<devices::RedSwallowKit> kit_;
  std::unique_ptr<devices::NatNetMocapSource> mocap_;
  std::unique_ptr<devices::CrtpDrone> drone_;
  timesync::ClockTracker kit_clock_, mocap_clock_, drone_clock_;  ///< continuous, over the daemon's life
  std::string surface_ = "table";
  double height_ = 0.56;
  bool devices_up_ = false, bringing_up_ = false;
  std::string bring_up_error_;

  std::shared_ptr<Run> run_;  ///< the current or last run
  bool running_ = false, abort_ = false, paused_ = false;
  std::string state_ = "idle";  ///< idle, starting, running, paused, waiting_for_operator, stopping
  std::optional<std::string> confirmed_by_;
  PointRecording* recording_ = nullptr;
  int seq_ = 0;
  double waited_s_ = 0;
  std::unique_ptr<boost::asio::steady_timer> wake_, motor_timer_, up_timer_;

  std::string lease_, lease_who_;
  double lease_until_ = 0;

  uint64_t next_event_ = 1;
  int next_listener_ = 1;
  std::map<int, Listener> listeners_;
  std::deque<Event> recent_;
  DaemonCounters counters_;
};

}  // namespace rig::app
