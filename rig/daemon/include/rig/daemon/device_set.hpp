#pragma once
// The bench's four drivers and what the daemon does with them as a set: bring-up (connect, home,
// the Crazyflie's telemetry block), recovery before a point (reconnect with backoff, Grbl soft
// reset and re-home, a new log block after a lost link), the streams of a recording (every kit
// record, mocap frame and telemetry sample of the open point goes into the PointRecording and to
// the storage writer), continuous clock tracking, and the devices' status.
//
// Threading: I/O thread only; the drivers' callbacks run there. Nothing blocks.
// Errors: Status values naming the device ("stand: …"); recovery reports each device's outcome as
// a "fault" event and never throws.

#include <functional>
#include <memory>
#include <string>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include "rig/analysis/point_analysis.hpp"
#include "rig/daemon/counters.hpp"
#include "rig/daemon/event_bus.hpp"
#include "rig/devices/crtp_drone.hpp"
#include "rig/devices/grbl_linear_stage.hpp"
#include "rig/devices/natnet_mocap_source.hpp"
#include "rig/devices/redswallow_kit.hpp"
#include "rig/storage/run_writer.hpp"
#include "rig/sweep/bench.hpp"
#include "rig/timesync/clock_fit.hpp"

namespace rig::daemon {

/// Where the devices are, after resolving ports and "sim:" endpoints.
struct Endpoints {
  std::string stand, kit, mocap, drone;  ///< paths; host:port for UDP; the drone's link URI
  std::string dongle;                    ///< host:port of a simulated dongle's air (radio:// only)
};

class DeviceSet {
 public:
  /// A device that dropped out is retried with backoff (0.25 s doubling to 2 s) for this long
  /// before a point, so a replug or a device reboot costs one point, not the rest of the sweep.
  static constexpr double kReconnectWindowS = 10;
  /// The kit streams this long at bring-up, into its clock tracker only, so that the first point
  /// of a run aligns on as long a baseline as the tenth (docs/protocols.md §5).
  static constexpr double kKitWarmUpS = 2.5;

  DeviceSet(boost::asio::io_context& io, const sweep::Bench& bench, const Endpoints& ep, storage::RunWriter& store,
            EventBus& bus, DaemonCounters& counters);
  ~DeviceSet();

  /// Starts bringing every device up in the background; status() shows the progress.
  void bring_up();
  /// Waits for a bring-up in progress, or brings the devices up now.
  boost::asio::awaitable<Status> ensure_up();
  /// Before a point: brings back what failed or dropped out since the last one. `cancelled`
  /// (abort, e-stop) ends the waiting.
  boost::asio::awaitable<void> recover(std::size_t position, std::function<bool()> cancelled);

  /// While set, the kit's records, mocap frames and telemetry go into `rec` and into the open
  /// point's rows (pulses numbered from 0). nullptr ends the recording.
  void record_into(analysis::PointRecording* rec);
  /// A new recording whose header carries the kit's sensors and their measured f_op.
  analysis::PointRecording new_recording() const;
  /// Starts the kit's stream into the current recording.
  void start_kit(std::function<void(Status)> done);
  /// Trigger → record whole at the host, at the configured window: the kit's minimum gap plus the
  /// record's time on the link (its timing reply).
  double kit_record_latency_s() const;
  /// The run's continuous clock trackers, fitted now, into `rec`.
  void fit_clocks(analysis::PointRecording& rec) const;

  /// Feed hold and motors off, at once (abort, e-stop, shutdown).
  void stop_motion();
  void close_all();

  bool up() const { return up_; }
  const std::string& bring_up_error() const { return bring_up_error_; }
  /// {"stand": {lifecycle, health, reason, x_mm, state}, "evalkit": …, "mocap": …, "crazyflie": …}
  nlohmann::json status() const;

  devices::GrblLinearStage& stand() { return *stand_; }
  devices::RedSwallowKit& kit() { return *kit_; }
  devices::NatNetMocapSource& mocap() { return *mocap_; }
  devices::CrtpDrone& drone() { return *drone_; }

 private:
  boost::asio::awaitable<Status> bring_up_devices();  ///< connect_all, recorded in up_ / bring_up_error_
  boost::asio::awaitable<Status> connect_all();
  boost::asio::awaitable<Status> home_stand();
  boost::asio::awaitable<Status> drone_telemetry();
  boost::asio::awaitable<Status> connect_mocap_and_drone();
  boost::asio::awaitable<Status> kit_warm_up(std::function<boost::asio::awaitable<Status>()> meanwhile);
  boost::asio::awaitable<Status> retry(std::string device, std::function<void(std::function<void(Status)>)> connect,
                                       std::function<bool()> cancelled);
  boost::asio::awaitable<Status> recover_stand(std::function<bool()> cancelled);
  void on_kit_record(const devices::KitRecord& k);

  boost::asio::io_context& io_;
  const sweep::Bench& bench_;
  storage::RunWriter& store_;
  EventBus& bus_;
  DaemonCounters& counters_;
  std::unique_ptr<devices::GrblLinearStage> stand_;
  std::unique_ptr<devices::RedSwallowKit> kit_;
  std::unique_ptr<devices::NatNetMocapSource> mocap_;
  std::unique_ptr<devices::CrtpDrone> drone_;
  timesync::ClockTracker kit_clock_, mocap_clock_, drone_clock_;  ///< continuous, over the daemon's life
  analysis::PointRecording* recording_ = nullptr;
  int seq_ = 0;
  bool up_ = false, bringing_up_ = false;
  std::string bring_up_error_;
  std::unique_ptr<boost::asio::steady_timer> up_timer_;
};

}  // namespace rig::daemon
