#pragma once
// The motion-capture driver: NatNet (protocols/natnet.hpp) over UDP, unicast. It learns the
// stream version from the server info, maps rigid-body ids to names from the model definitions,
// keeps the subscription alive (keep-alive each second), and delivers one sample per frame for
// the configured body, converted from Motive's Y-up frame to the rig frame (x along the rail,
// y across, z up; metres). Samples carry the server's mid-exposure time (its clock, seconds) and
// the host arrival time (rig::steady_now_s), for the time-sync fit.
// connect() completes once: ok, Timeout (no server info within 2 s), Permanent (no such rigid
// body; the error lists the server's). Health degrades when frames stop for 0.5 s; malformed and
// untracked frames are counted, never fatal. Threading: I/O thread only; no call blocks.

#include <array>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/natnet.hpp"
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"
#include "rig/log/log.hpp"

namespace rig::devices {

struct MocapSample {
  int32_t frame = 0;
  double t_exposure_s = 0;  ///< server clock: mid-exposure ticks / clock rate
  double host_time_s = 0;   ///< steady-clock arrival on the host
  /// Motive's own latency, mid-exposure → transmit, from the frame's timestamps (NatNet ≥ 3);
  /// NaN when the server sends none. The network's share is not in it.
  double latency_s = std::numeric_limits<double>::quiet_NaN();
  bool tracked = false;
  std::array<double, 3> pos{};   ///< rig frame [m]
  std::array<double, 4> quat{};  ///< Motive qx, qy, qz, qw
};

struct MocapStats {
  uint64_t frames = 0, untracked = 0, malformed = 0;
};

class NatNetMocapSource {
 public:
  using Done = std::function<void(Status)>;
  using Sink = std::function<void(const MocapSample&)>;

  NatNetMocapSource(boost::asio::io_context& io, std::string host, uint16_t command_port, int32_t rigid_body_id);
  ~NatNetMocapSource();

  void connect(Done done);  ///< server info and model definitions; frames flow into the sink
  void set_sink(Sink s) { sink_ = std::move(s); }
  void close();

  const protocols::natnet::ServerInfo& server() const { return info_; }
  const std::string& body_name() const { return body_name_; }
  const MocapStats& stats() const { return stats_; }
  Lifecycle lifecycle() const { return lifecycle_; }
  Health health() const;

 private:
  void receive();
  void on_datagram(std::string_view d);
  void send(uint16_t id, std::string_view payload = {});
  void keepalive();

  boost::asio::io_context& io_;
  boost::asio::ip::udp::socket sock_;
  boost::asio::ip::udp::endpoint server_, from_;
  boost::asio::steady_timer timer_, keepalive_;
  std::array<char, 65536> buf_{};
  int32_t body_id_;
  std::string body_name_;
  protocols::natnet::ServerInfo info_;
  bool have_info_ = false;
  Done pending_;
  Sink sink_;
  MocapStats stats_;
  double last_frame_s_ = 0;
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
  std::shared_ptr<spdlog::logger> trace_ = log::get("mocap");  // datagrams in hex at trace
};

}  // namespace rig::devices
