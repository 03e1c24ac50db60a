#pragma once
// Role interface of the drone (motors and telemetry), and its CRTP driver over UDP
// (protocols/crtp.hpp; firmware behaviour: protocols/docs/crazyflie-behaviour.md).
//
// connect() runs cflib's sequence (link source, protocol version ≥ 4 for the V2 TOCs, log reset,
// both TOCs). Parameters are set by name (read-only ones refused before sending), log blocks are
// created within the firmware's 26-byte limit and stream into a sink with the drone's 24-bit ms
// timestamp unwrapped. Motor safety: from connect on, RPYT setpoints (thrust 0 until spin())
// and the firmware's e-stop watchdog go out at 20 Hz, so the link and its log blocks stay alive
// and if this process dies the drone locks within 1 s; estop() locks it at once. Requests are matched by
// port/channel/command, have a timeout, and idempotent ones are retried (UDP drops). Threading: I/O thread only.

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/crtp.hpp"
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"

namespace rig::devices {

struct TelemetrySample {
  uint8_t block = 0;
  double t_drone_s = 0;  ///< drone clock, 24-bit ms timestamp unwrapped
  double host_time_s = 0;
  std::vector<std::pair<std::string, double>> values;  ///< "group.name" → value
};

class CrtpDrone {
 public:
  using Done = std::function<void(Status)>;
  using Sink = std::function<void(const TelemetrySample&)>;

  CrtpDrone(boost::asio::io_context& io, std::string host, uint16_t port);
  ~CrtpDrone();

  void connect(Done done);
  void set_param(const std::string& name, double value, Done done);
  /// Log block `id` with `vars` ("group.name") every `period_ms` (10..2540, multiple of 10).
  void start_log(uint8_t id, const std::vector<std::string>& vars, int period_ms, Sink sink, Done done);
  void stop_log(uint8_t id, Done done);
  /// Spin the motors at `thrust` (0..1) with RPYT setpoints and the e-stop watchdog armed.
  void spin(double thrust);
  /// Thrust to 0 (setpoints continue at zero thrust; the watchdog stays armed).
  void stop_motors() { spin(0.0); }
  /// Emergency stop: latching until the drone reboots.
  void estop();
  void supervisor_state(std::function<void(Result<uint16_t>)> done);
  void close();

  bool has_log(const std::string& name) const { return log_toc_.count(name) > 0; }
  bool has_param(const std::string& name) const { return param_toc_.count(name) > 0; }
  Lifecycle lifecycle() const { return lifecycle_; }
  /// Faulted while the link is silent for more than 0.5 s with telemetry running (the drone
  /// streams at ≥ 10 Hz, so silence is a lost link, not a quiet drone); otherwise as last set.
  Health health() const;

 private:
  struct Pending {
    protocols::crtp::Packet request;
    std::function<bool(const protocols::crtp::Packet&)> match;
    std::function<void(Result<protocols::crtp::Packet>)> done;
    int retries;
  };
  void request(protocols::crtp::Packet p, std::function<bool(const protocols::crtp::Packet&)> match,
               std::function<void(Result<protocols::crtp::Packet>)> done, int retries = 2);
  void send_next();
  void send_raw(const protocols::crtp::Packet& p);
  void receive();
  void on_packet(const protocols::crtp::Packet& p);
  void fetch_toc(uint8_t port, std::function<void(Status)> done);
  void setpoint_tick();

  boost::asio::io_context& io_;
  boost::asio::ip::udp::socket sock_;
  boost::asio::ip::udp::endpoint peer_;
  boost::asio::steady_timer timeout_, setpoint_timer_;
  std::array<char, 64> buf_{};
  std::deque<Pending> queue_;
  bool in_flight_ = false;
  std::map<std::string, protocols::crtp::TocItem> log_toc_, param_toc_;
  std::map<uint8_t, std::pair<std::vector<std::pair<std::string, uint8_t>>, Sink>> blocks_;
  uint32_t last_ts_ = 0;
  uint64_t ts_wraps_ = 0;
  double thrust_ = 0;
  bool spinning_ = false, thrust_unlocked_ = false;
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  double last_rx_s_ = 0;
  Health health_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::devices
