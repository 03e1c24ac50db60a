#pragma once
// Simulated Crazyflie 2.1 with a Flow deck v2, answering CRTP as the firmware does
// (protocols/docs/crtp-notes.md, behaviour summary in protocols/docs/crazyflie-behaviour.md):
// link source/echo/null, platform version and arming, the memory port (six memories, the deck's
// one-wire image and the EEPROM config block; crazyflie_memory.cpp), the param subsystem (TOC V2,
// read, write, set-by-name, default values and extended types; read-only writes get no reply;
// crazyflie_params.cpp), the log subsystem (TOC V2, create/append/delete/start/stop/reset with
// the firmware's errno replies, data packets with the 24-bit ms timestamp), the supervisor port
// (state bits, arm, e-stop, e-stop watchdog), the localization e-stop packets, and the RPYT and
// generic commanders with the firmware's priorities (crazyflie_commander.cpp).
//
// One CRTP state behind two links: UDP (one packet per datagram, replies to the last peer) and
// CPX over a 576000-baud pseudo-terminal (cflib's serial://).
//
// Firmware behaviour the daemon's motor safety depends on, reproduced here:
//  * motorPowerSet.enable/m1..m4 override the motor ratios *below* the supervisor: they apply
//    while disarmed, locked or e-stopped, and nothing clears them on link loss;
//  * the e-stop watchdog (first 0x04 arms it) locks the supervisor after 1000 ms without one:
//    commander thrust stops, motorPowerSet does not;
//  * setpoints at CRTP priority shut out the high-level commander's 100 Hz null setpoints until
//    notify-setpoint-stop; older than 500 ms they level out, older than 2000 ms lock (while
//    flying: a motor above idle within the last 2 s);
//  * a generic setpoint of the wrong size is the firmware's ASSERT: it reboots;
//  * with no packet for link_timeout (1000 ms, as the radio link) every log block is deleted.
// Sensors: PMW3901 flow (accumulating counts, noise and squal from the surface texture), VL53L1
// range every 25 ms, gyro and accelerometer from the drone's motion, a complementary filter standing
// in for the EKF, battery voltage sagging with thrust. Threading: I/O thread.

#include <array>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/crazyradio.hpp"
#include "protocols/crtp.hpp"
#include "sim/devices/evalkit_device.hpp"
#include "sim/runtime/lag_meter.hpp"
#include "sim/runtime/pty_endpoint.hpp"
#include "sim/world/world.hpp"

namespace rig::sim {

struct CrazyflieConfig {
  uint16_t udp_port = 19850;  ///< 0: any free port
  double link_timeout_s = 1.0;
  uint8_t protocol_version = 12;
  double light = 1.0;  ///< 0 dark .. 1 lit: the flow sensor needs light
  /// Motor ratio (0..1) the controller settles at for a setpoint that controls height (hover,
  /// velocity, position) while the stand holds the drone: a modelling choice, not firmware.
  double hover_thrust = 0.55;
};

class Crazyflie {
 public:
  using Packet = protocols::crtp::Packet;
  using Sink = std::function<void(const Packet&)>;

  Crazyflie(boost::asio::io_context& io, World& world, const SimTime& time, CrazyflieConfig cfg, uint64_t seed);

  /// A packet from a link; replies and log data go to `sink` (the last active link).
  void receive(const Packet& p, Sink sink);
  /// Fault: the link is dead for `seconds` (nothing in, nothing out).
  void link_loss(double seconds) { dead_until_ = time_.now() + seconds; }
  /// The radio hears nothing now (booting, or a link-loss fault).
  bool radio_silent() const { return time_.now() < dead_until_; }
  double thrust() const { return thrust_; }
  uint16_t supervisor_bits() const;
  std::size_t log_blocks() const { return blocks_.size(); }
  /// Times the firmware reset itself (an ASSERT on a malformed setpoint).
  uint64_t reboots() const { return reboots_; }
  /// How late log blocks left against their grid.
  const LagMeter& lag() const { return lag_; }

 private:
  struct Param {
    std::string group, name;
    uint8_t type;
    double value;
    double default_value;  ///< what "get default value" answers (none for read-only ones)
  };
  struct LogVar {
    std::string group, name;
    uint8_t type;
    std::function<double()> value;
  };
  struct Block {
    std::vector<std::pair<std::size_t, uint8_t>> ops;  // var index, fetch type
    int period_ms = 0;
    bool running = false;
    std::unique_ptr<boost::asio::steady_timer> timer;
  };

  void link_port(const Packet& p);
  void platform_port(const Packet& p);
  static std::vector<Param> param_table();
  void param_port(const Packet& p);
  void param_misc(const Packet& p);
  void mem_port(const Packet& p);
  void rpyt_port(const Packet& p);
  void generic_port(const Packet& p);
  void apply_setpoint(const protocols::crtp::Setpoint& sp, int priority);
  void high_level_feed();
  double commanded_ratio() const;
  void reboot();
  void param_write(const Packet& p);
  void param_set_by_name(const Packet& p);
  void log_port(const Packet& p);
  void supervisor_port(const Packet& p);
  /// `reuse`: the firmware answers by editing the received packet, so its header bits stay.
  void send(uint8_t port, uint8_t channel, std::string data, bool reuse = false);
  void log_control(const Packet& p);
  void run_block(uint8_t id, uint64_t gen, double due);
  void lock();                            ///< the supervisor's Locked state (e-stop, its watchdog, stabilizer.stop)
  void sensor_tick();                     ///< timer: motors, link watchdog, sensors up to now
  void advance_sensors(double t);         ///< runs the sensor grid up to t
  void sensor_step(double t, double dt);  ///< one flow/estimator step at grid instant t
  void update_motors(double now);
  uint32_t toc_crc(bool log) const;
  int find_param(const std::string& g, const std::string& n) const;
  double param(const std::string& g, const std::string& n) const {
    return params_[static_cast<std::size_t>(find_param(g, n))].value;
  }

  boost::asio::io_context& io_;
  World& world_;
  const SimTime& time_;
  CrazyflieConfig cfg_;
  Rng rng_;
  Sink sink_;
  bool request_bits_ = false;  // header bits 2–3 of the packet being answered
  std::vector<Param> params_;
  std::vector<LogVar> logs_;
  std::map<uint8_t, Block> blocks_;
  uint64_t block_gen_ = 0;
  boost::asio::steady_timer sensor_timer_;
  double last_rx_ = 0, dead_until_ = -1;
  // Supervisor.
  bool armed_ = true, locked_ = false, flying_ = false, estop_wd_armed_ = false;
  double estop_wd_last_ = 0;
  static constexpr double kBootS = 1.0;  ///< radio silent while the firmware boots
  int priority_ = protocols::crtp::commander::kPriorityDisable;
  protocols::crtp::Setpoint setpoint_;
  double setpoint_t_ = -1e9, last_spin_t_ = -1e9;
  bool thrust_locked_ = true;
  bool level_out_ = false;  ///< the supervisor's WarningLevelOut: setpoint older than 500 ms while flying
  uint64_t reboots_ = 0;
  double thrust_ = 0;  // applied, 0..1
  std::array<double, 4> motor_ratio_{};
  // Sensors.
  std::array<double, 2> flow_accum_{}, flow_delta_{};
  double squal_ = 0, zrange_mm_ = 0, next_zrange_ = 0, v_est_ = 0, vbat_ = 4.1, t_sensor_ = 0;
  double sample_t_ = 0;  ///< the instant log values describe: the running block's grid instant
  double gyro_bias_ = 0;
  LagMeter lag_;
};

/// CRTP over UDP: one datagram per packet; answers cflib's scan byte 0xFF.
class CrazyflieUdp {
 public:
  CrazyflieUdp(boost::asio::io_context& io, Crazyflie& cf, uint16_t port);
  uint16_t port() const { return sock_.local_endpoint().port(); }

 private:
  void receive();
  Crazyflie& cf_;
  boost::asio::ip::udp::socket sock_;
  boost::asio::ip::udp::endpoint from_, peer_;
  std::array<char, 64> buf_{};
};

/// The Crazyflie's nRF51 radio on the simulated air (protocols::crazyradio::air): ESB in PRX
/// mode, one ACK per uplink carrying a queued downlink packet or the null ACK, safelink
/// (protocols::crazyradio::CrazyflieEsb). An uplink on another channel, rate or address is not
/// heard; with `loss` each packet on the air (the uplink, then its ACK) is lost with that
/// probability. The ACK's payload is chosen when the uplink arrives, before the firmware has
/// handled it, so a reply goes out with a later ACK, as on the real radio.
struct CrazyflieRadioConfig {
  uint16_t port = 19851;             ///< UDP port of the air; 0: any free port
  protocols::crazyradio::Uri tuned;  ///< channel, rate and address the Crazyflie listens on
  double loss = 0;
  std::size_t queue_limit = 64;  ///< downlink packets waiting (the firmware's CRTP TX queue)
};

class CrazyflieRadio {
 public:
  CrazyflieRadio(boost::asio::io_context& io, Crazyflie& cf, CrazyflieRadioConfig cfg, uint64_t seed);
  uint16_t port() const { return sock_.local_endpoint().port(); }
  void set_loss(double p) { cfg_.loss = p; }
  struct Stats {
    uint64_t uplinks = 0, heard = 0, acks = 0, mistuned = 0, downlink_dropped = 0;
  };
  const Stats& stats() const { return stats_; }

 private:
  void receive();
  void on_uplink(const protocols::crazyradio::air::Uplink& u);
  bool lost() { return cfg_.loss > 0 && rng_.uniform() < cfg_.loss; }
  Crazyflie& cf_;
  CrazyflieRadioConfig cfg_;
  Rng rng_;
  protocols::crazyradio::CrazyflieEsb esb_;
  boost::asio::ip::udp::socket sock_;
  boost::asio::ip::udp::endpoint from_;
  std::array<char, 128> buf_{};
  Stats stats_;
};

/// CRTP in CPX frames on a pseudo-terminal at 576000 baud, with cflib's clear-to-send tokens.
class CrazyflieCpx {
 public:
  CrazyflieCpx(boost::asio::io_context& io, Crazyflie& cf, std::string link);
  PtyEndpoint& endpoint() { return pty_; }

 private:
  void on_bytes(std::string_view b);
  void flush();
  void sync_tick();
  Crazyflie& cf_;
  PtyEndpoint pty_;
  boost::asio::steady_timer sync_timer_;
  protocols::crtp::cpx::Decoder dec_;
  std::deque<std::string> out_;
  bool synced_ = false, host_ready_ = false;
};

}  // namespace rig::sim
