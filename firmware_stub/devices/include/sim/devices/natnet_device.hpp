#pragma once
// Simulated motion capture: an OptiTrack Motive server speaking NatNet 3.1 over UDP
// (protocols/natnet.hpp, protocols/docs/natnet-notes.md). Command socket on 127.0.0.1:1510,
// frames sent from the data socket (1511) to every client that connected (unicast), at a fixed
// rate (default 120 Hz, up to 360 Hz). One rigid body: the drone, its pivot a marker above the
// centre of mass, in Motive's Y-up frame (X along the rail, Y up, Z = −world y).
// Realism: position noise, a latency between mid-exposure and transmit, occasional untracked
// frames, dropout bursts on request, the NatNet clock from the world's "natnet" device clock.
// Threading: I/O thread.

#include <array>
#include <map>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/natnet.hpp"
#include "sim/devices/evalkit_device.hpp"
#include "sim/runtime/lag_meter.hpp"
#include "sim/world/world.hpp"

namespace rig::sim {

struct NatNetConfig {
  uint16_t command_port = 1510, data_port = 1511;  ///< 0: any free port (tests)
  double rate_hz = 120;
  int32_t rigid_body_id = 1;
  std::string rigid_body_name = "batdeck";
  std::array<double, 3> marker_offset_m{0, 0, 0.03};  ///< pivot above the CoM, body frame
  double position_noise_m = 0.0002;
  double latency_s = 0.004;  ///< mid-exposure → transmit
  double untracked_probability = 0.002;
  double client_timeout_s = 30;  ///< unicast clients silent this long are dropped
};

class NatNetDevice {
 public:
  NatNetDevice(boost::asio::io_context& io, World& world, const SimTime& time, NatNetConfig cfg, uint64_t seed);

  uint16_t command_port() const { return cmd_.local_endpoint().port(); }
  uint16_t data_port() const { return data_.local_endpoint().port(); }
  /// Fault: no rigid body is tracked for `seconds` (frames keep coming, marked untracked).
  void dropout(double seconds) { dropout_until_ = time_.now() + seconds; }
  /// Fault: the server stops sending frames (and answering) until resumed.
  void set_silent(bool s) { silent_ = s; }
  std::size_t clients() const { return clients_.size(); }
  /// How late frames left against their exposure grid (+ the configured latency).
  const LagMeter& lag() const { return lag_; }

 private:
  void receive();
  void handle(const std::string& datagram, const boost::asio::ip::udp::endpoint& from);
  void tick();
  uint64_t ticks(double t_world);
  void send_to(const boost::asio::ip::udp::endpoint& to, std::string bytes, bool from_data_socket);

  boost::asio::io_context& io_;
  World& world_;
  const SimTime& time_;
  NatNetConfig cfg_;
  boost::asio::ip::udp::socket cmd_, data_;
  boost::asio::steady_timer timer_;
  std::array<char, 2048> rbuf_{};
  boost::asio::ip::udp::endpoint from_;
  std::map<boost::asio::ip::udp::endpoint, double> clients_;  // → last heard (sim time)
  Rng rng_;
  int32_t frame_ = 0;
  double t0_ = 0, dropout_until_ = -1;
  bool silent_ = false;
  LagMeter lag_;
};

}  // namespace rig::sim
