#pragma once
// Simulated motion capture: an OptiTrack Motive 3.1 server streaming NatNet 4.1 over UDP, unicast
// (protocols/natnet.hpp; protocols/docs/natnet-notes.md §7 says what each behaviour is based on).
// Command socket on 127.0.0.1:<command_port>: server info, model definitions, requests, echo.
// Frames leave from a data socket on an ephemeral port, at a fixed rate (default 120 Hz, up to
// 360 Hz), to:
//  * every client endpoint that sent NAT_CONNECT (Motive's rule: the connect's source address and
//    port, usually the client's command socket), from its first model-definition request on (or
//    0.25 s after the connect), until `client_timeout_s` passes without a NAT_KEEPALIVE from it
//    (Motive: ~10 s); an expired client is sent NAT_DISCONNECTBYTIMEOUT;
//  * (sim only, `also_to_data_port`) once per distinct client IP, to <IP>:<DataPort>, for clients
//    that listen on the DataPort (libmotioncapture). Not expired: such clients send no keep-alives.
//    Skipped where <IP>:<DataPort> is itself a registered client.
// The advertised DataPort is never bound by the sim, so a client on the same host can bind
// 0.0.0.0:<DataPort> (Linux delivers a datagram to an exact-address bind before a wildcard one).
// One rigid body: the drone, its pivot above the centre of mass, with a marker constellation
// streamed as a marker set named after the body, the "all" set, and labelled markers; Motive's
// Y-up frame (X along the rail, Y up, Z = −world y).
// Realism: position noise, a latency between mid-exposure and transmit, occasional untracked
// frames, dropout bursts on request, the NatNet clock from the world's "natnet" device clock.
// Threading: I/O thread.

#include <array>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/natnet.hpp"
#include "sim/devices/evalkit_device.hpp"
#include "sim/runtime/lag_meter.hpp"
#include "sim/world/world.hpp"

namespace rig::sim {

struct NatNetConfig {
  uint16_t command_port = 1510;  ///< 0: any free port (tests)
  uint16_t data_port = 1511;     ///< advertised DataPort, never bound by the sim; 0: a free port (tests)
  double rate_hz = 120;
  int32_t rigid_body_id = 1;
  std::string rigid_body_name = "batdeck";
  std::array<double, 3> marker_offset_m{0, 0, 0.03};  ///< pivot above the CoM, body frame
  /// Marker positions from the pivot, body frame (x forward, y left, z up), metres.
  std::vector<std::array<double, 3>> markers_m{
      {0.045, 0, 0}, {-0.035, 0.035, 0}, {-0.035, -0.035, 0}, {0, 0.025, 0.015}};
  double marker_diameter_m = 0.0095;
  double position_noise_m = 0.0002;
  double latency_s = 0.004;  ///< mid-exposure → transmit
  double untracked_probability = 0.002;
  double client_timeout_s = 10;   ///< a client that sends no keep-alive this long is dropped
  bool also_to_data_port = true;  ///< also send one copy per client IP to <IP>:<DataPort>
};

class NatNetDevice {
 public:
  NatNetDevice(boost::asio::io_context& io, World& world, const SimTime& time, NatNetConfig cfg, uint64_t seed);

  uint16_t command_port() const { return cmd_.local_endpoint().port(); }
  uint16_t data_port() const { return data_port_; }  ///< advertised in the server info
  /// Fault: no rigid body is tracked for `seconds` (frames keep coming, marked untracked).
  void dropout(double seconds) { dropout_until_ = time_.now() + seconds; }
  /// Fault: the server stops sending frames, answering and expiring clients until resumed (as if
  /// Motive hung); on resume every client counts as just heard from.
  void set_silent(bool s);
  std::size_t clients() const { return clients_.size(); }
  /// How late frames left against their exposure grid (+ the configured latency).
  const LagMeter& lag() const { return lag_; }

 private:
  struct Client {
    double connected_s = 0, heard_s = 0;  ///< sim time of the connect, of the last keep-alive
    bool described = false;               ///< has asked for the model definitions
  };
  void receive();
  void handle(const std::string& datagram, const boost::asio::ip::udp::endpoint& from);
  void tick();
  void expire(double now);
  protocols::natnet::Frame frame(double t_exposure, double now);
  protocols::natnet::ModelDef model_def() const;
  uint64_t ticks(double t_world);
  void send_to(const boost::asio::ip::udp::endpoint& to, std::string bytes, bool from_data_socket);

  boost::asio::io_context& io_;
  World& world_;
  const SimTime& time_;
  NatNetConfig cfg_;
  boost::asio::ip::udp::socket cmd_, data_;
  uint16_t data_port_ = 0;
  boost::asio::steady_timer timer_;
  std::array<char, 2048> rbuf_{};
  boost::asio::ip::udp::endpoint from_;
  std::map<boost::asio::ip::udp::endpoint, Client> clients_;
  std::set<boost::asio::ip::address> data_port_ips_;   ///< IPs that connected: <IP>:<DataPort> copies
  std::string last_frame_;                             ///< answers NAT_REQUEST_FRAMEOFDATA
  std::vector<boost::asio::ip::udp::endpoint> polls_;  ///< polls that came before the first frame
  Rng rng_, marker_rng_;
  int32_t frame_ = 0;
  double t0_ = 0, dropout_until_ = -1;
  bool silent_ = false;
  LagMeter lag_;
};

}  // namespace rig::sim
