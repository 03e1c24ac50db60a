#include "sim/devices/natnet_device.hpp"

#include <cmath>
#include <cstring>
#include <memory>

namespace rig::sim {
namespace nn = protocols::natnet;
using boost::asio::ip::udp;

NatNetDevice::NatNetDevice(boost::asio::io_context& io, World& world, const SimTime& time, NatNetConfig cfg,
                           uint64_t seed)
    : io_(io),
      world_(world),
      time_(time),
      cfg_(std::move(cfg)),
      cmd_(io),
      data_(io),
      timer_(io),
      rng_(hash_seed(seed, 61)) {
  const auto lo = boost::asio::ip::make_address("127.0.0.1");
  cmd_.open(udp::v4());
  cmd_.bind({lo, cfg_.command_port});
  data_.open(udp::v4());
  data_.bind({lo, cfg_.data_port});
  receive();
  t0_ = time_.now();
  tick();
}

uint64_t NatNetDevice::ticks(double t) {
  return static_cast<uint64_t>(std::max(0.0, world_.clock("natnet").local_exact(t)) * 1e9);
}

void NatNetDevice::send_to(const udp::endpoint& to, std::string bytes, bool from_data) {
  auto buf = std::make_shared<std::string>(std::move(bytes));
  (from_data ? data_ : cmd_)
      .async_send_to(boost::asio::buffer(*buf), to, [buf](boost::system::error_code, std::size_t) {});
}

void NatNetDevice::receive() {
  cmd_.async_receive_from(boost::asio::buffer(rbuf_), from_, [this](boost::system::error_code ec, std::size_t n) {
    if (ec == boost::asio::error::operation_aborted) return;
    if (!ec && !silent_) handle(std::string(rbuf_.data(), n), from_);
    receive();
  });
}

void NatNetDevice::handle(const std::string& d, const udp::endpoint& from) {
  const auto m = nn::split(d);
  if (!m) return;  // a truncated datagram: Motive ignores it
  const auto& [h, payload] = *m;
  const double now = time_.now();
  switch (h.id) {
    case nn::kConnect:
    case nn::kDiscovery: {
      nn::ServerInfo si;
      si.data_port = data_port();
      clients_[from] = now;
      send_to(from, nn::encode_server_info(si), false);
      break;
    }
    case nn::kRequestModelDef: {
      nn::RigidBodyDescription b;
      b.name = cfg_.rigid_body_name;
      b.id = cfg_.rigid_body_id;
      b.markers.push_back({0, 0, 0});
      send_to(from, nn::encode_model_def({b}), false);
      break;
    }
    case nn::kKeepAlive:
      if (clients_.count(from)) clients_[from] = now;
      break;
    case nn::kDisconnect:
      clients_.erase(from);
      break;
    case nn::kEchoRequest: {
      uint64_t stamp = 0;
      if (payload.size() >= 8) std::memcpy(&stamp, payload.data(), 8);
      send_to(from, nn::encode_echo_response(stamp, ticks(now)), false);
      break;
    }
    case nn::kRequest: {
      const std::string cmd(payload.data(), strnlen(payload.data(), payload.size()));
      if (cmd == "FrameRate") {
        const float r = static_cast<float>(cfg_.rate_hz);
        std::string p(4, '\0');
        std::memcpy(p.data(), &r, 4);
        send_to(from, nn::message(nn::kResponse, p), false);
      } else if (cmd == "Disconnect") {
        clients_.erase(from);
        send_to(from, nn::message(nn::kResponse, std::string("Disconnected\0", 13)), false);
      } else {
        send_to(from, nn::message(nn::kUnrecognizedRequest), false);
      }
      break;
    }
    default:
      send_to(from, nn::message(nn::kUnrecognizedRequest), false);
  }
}

void NatNetDevice::tick() {
  // Frame k is exposed at t0 + k/rate and transmitted `latency` later.
  const double t_exp = t0_ + frame_ / cfg_.rate_hz;
  timer_.expires_at(time_.at(t_exp + cfg_.latency_s));
  timer_.async_wait([this, t_exp](boost::system::error_code ec) {
    if (ec) return;
    const double now = time_.now();
    lag_.record(std::max(0.0, now - (t_exp + cfg_.latency_s)));
    for (auto it = clients_.begin(); it != clients_.end();) {
      it = now - it->second > cfg_.client_timeout_s ? clients_.erase(it) : std::next(it);
    }
    if (!silent_ && !clients_.empty()) {
      const BodyState b = world_.body(t_exp);
      nn::Frame f;
      f.frame_number = frame_;
      f.timestamp_s = frame_ / cfg_.rate_hz;
      f.mid_exposure_ticks = ticks(t_exp);
      f.data_received_ticks = ticks(t_exp + 0.6 * cfg_.latency_s);
      f.transmit_ticks = ticks(now);
      nn::RigidBody rb;
      rb.id = cfg_.rigid_body_id;
      rb.tracked = now >= dropout_until_ && rng_.uniform() >= cfg_.untracked_probability;
      if (rb.tracked) {
        const Vec3 p = body_point(b, {cfg_.marker_offset_m[0], cfg_.marker_offset_m[1], cfg_.marker_offset_m[2]});
        const double s = cfg_.position_noise_m;
        // World (x along the rail, z up) → Motive Y-up: X = x, Y = z, Z = −y.
        rb.pos = {static_cast<float>(p.x + s * rng_.normal()), static_cast<float>(p.z + s * rng_.normal()),
                  static_cast<float>(-p.y + s * rng_.normal())};
        // Pitch about world +y is a rotation about Motive −Z.
        rb.quat = {0.0f, 0.0f, static_cast<float>(-std::sin(b.pitch / 2)), static_cast<float>(std::cos(b.pitch / 2))};
        rb.mean_error = static_cast<float>(s);
      }
      f.bodies.push_back(rb);
      const std::string bytes = nn::encode_frame(f);
      for (const auto& [ep, _] : clients_) send_to(ep, bytes, true);
    }
    ++frame_;
    tick();
  });
}

}  // namespace rig::sim
