#pragma once
// The Crazyflie driver: CRTP (protocols/crtp.hpp; firmware behaviour:
// protocols/docs/crazyflie-behaviour.md) over a CrtpLink (crtp_link.hpp; UDP by default).
//
// connect() runs cflib's sequence: link source, protocol version ≥ 4 (the V2 TOCs), log reset,
// both TOCs. Parameters are set by name (read-only ones refused before sending); log blocks are
// created within the firmware's 26-byte limit and stream into a sink with the drone's 24-bit ms
// timestamp unwrapped (seconds). Motor safety: from connect on, RPYT setpoints (thrust 0 until
// spin()) and the firmware's e-stop watchdog go out at 20 Hz, so the link and its log blocks stay
// alive and if this process dies the drone locks within 1 s; estop() locks it at once.
// Requests go out one at a time (request_queue.hpp), are matched by port/channel/command, time
// out after 0.3 s, and idempotent ones are resent twice (links lose packets).
//
// Every operation completes exactly once, on the I/O thread, with a Status or Result: Timeout,
// Rejected (the firmware refused), InvalidArgument (refused before sending: unknown or read-only
// name, block too big), Permanent (not a Crazyflie, protocol too old, cannot open the link),
// Cancelled (close(), or the driver destroyed). Threading: I/O thread only; no call blocks.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/crtp.hpp"
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"
#include "rig/devices/crtp_link.hpp"
#include "rig/devices/request_queue.hpp"

namespace rig::devices {

struct TelemetrySample {
  uint8_t block = 0;
  double t_drone_s = 0;                                ///< drone clock, 24-bit ms timestamp unwrapped
  double host_time_s = 0;                              ///< steady-clock arrival (rig::steady_now_s)
  std::vector<std::pair<std::string, double>> values;  ///< "group.name" → value
};

class CrtpDrone {
 public:
  using Done = std::function<void(Status)>;
  using Sink = std::function<void(const TelemetrySample&)>;

  /// Over UDP to host:port (rig-sim's crtp_udp, or a bridge).
  CrtpDrone(boost::asio::io_context& io, std::string host, uint16_t port);
  CrtpDrone(boost::asio::io_context& io, std::unique_ptr<CrtpLink> link);
  /// Stops the setpoints at once: the drone's watchdog then locks it within 1 s.
  ~CrtpDrone();

  void connect(Done done);
  void set_param(const std::string& name, double value, Done done);
  /// Reads a parameter's value: InvalidArgument for a name not in the TOC, Rejected for the
  /// firmware's error status.
  void get_param(const std::string& name, std::function<void(Result<double>)> done);
  /// Log block `id` with `vars` ("group.name") every `period_ms` (10..2540, multiple of 10).
  void start_log(uint8_t id, const std::vector<std::string>& vars, int period_ms, Sink sink, Done done);
  void stop_log(uint8_t id, Done done);
  /// Spin the motors at `thrust` (0..1) with RPYT setpoints and the e-stop watchdog armed.
  void spin(double thrust);
  /// Motors off the way Bitcraze's own scripts end (MotionCommander.land): a stop setpoint on
  /// the generic port, then notify-setpoint-stop (the pair on kStopSetpoints ticks, as UDP has
  /// no resend), which hands the commander back to the high-level commander's null
  /// setpoints, so the supervisor's setpoint watchdog never locks a drone that was only stopped.
  /// The e-stop watchdog ticks go on. No effect before the first spin().
  void stop_motors();
  /// The motors were told to run: spin() above 0, and no stop_motors() or estop() since.
  bool motors_on() const { return thrust_ > 0 && !commander_released_; }
  static constexpr int kStopSetpoints = 3;
  /// Emergency stop: latching until the drone reboots.
  void estop();
  /// The supervisor's state bitfield (protocols::crtp::supervisor::kIsArmed, kLocked, …).
  void supervisor_state(std::function<void(Result<uint16_t>)> done);
  void close();

  bool has_log(const std::string& name) const { return log_toc_.count(name) > 0; }
  /// The CRTP protocol version the firmware reported at connect (0 before).
  int protocol_version() const { return protocol_version_; }
  /// The radio link's quality (none over UDP).
  std::optional<LinkQuality> link_quality() const { return link_->quality(); }
  bool has_param(const std::string& name) const { return param_toc_.count(name) > 0; }
  Lifecycle lifecycle() const { return lifecycle_; }
  /// Faulted while the link is silent for more than 0.5 s with telemetry running (the drone
  /// streams at ≥ 10 Hz, so silence is a lost link, not a quiet drone); degraded while a radio
  /// link ACKs less than half of its recent packets; otherwise as last set.
  Health health() const;
  static constexpr double kPoorLinkAckRate = 0.5;
  static constexpr uint32_t kPoorLinkMinTransfers = 50;

 private:
  using Packet = protocols::crtp::Packet;
  using Requests = RequestQueue<Packet>;
  using Toc = std::map<std::string, protocols::crtp::TocItem>;
  struct Block {
    std::vector<std::pair<std::string, uint8_t>> vars;  ///< name, log type
    Sink sink;
  };

  void request(Packet p, Requests::Match match, Requests::Done done, int retries = 2);
  struct Query {
    Packet packet;
    Requests::Match match;
  };
  boost::asio::awaitable<Result<Packet>> ask(const Query& q);
  Error timed_out(const Requests::Request& r);
  boost::asio::awaitable<Status> connect_sequence(std::shared_ptr<bool> alive);
  boost::asio::awaitable<Status> fetch_toc(uint8_t port, Toc& toc);
  boost::asio::awaitable<Status> start_log_sequence(std::shared_ptr<bool> alive, uint8_t id, Packet create, Block block,
                                                    int period_ms);
  void on_packet(const Packet& p);
  void on_log_data(const Packet& p);
  void setpoint_tick();

  boost::asio::io_context& io_;
  std::unique_ptr<CrtpLink> link_;
  Requests requests_;
  boost::asio::steady_timer setpoint_timer_;
  Toc log_toc_, param_toc_;
  std::map<uint8_t, Block> blocks_;
  int protocol_version_ = 0;
  uint32_t last_ts_ = 0;
  uint64_t ts_wraps_ = 0;
  double thrust_ = 0;
  bool spinning_ = false, thrust_unlocked_ = false;
  int stops_left_ = 0;               ///< stop setpoints still to send before the hand-over
  bool commander_released_ = false;  ///< notify-setpoint-stop sent: no RPYT until the next spin
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  double last_rx_s_ = 0;
  Health health_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::devices
