#include "sim/devices/natnet_device.hpp"

#include <cmath>
#include <cstring>
#include <memory>

namespace rig::sim {
namespace nn = protocols::natnet;
using boost::asio::ip::udp;

namespace {
// Sim only: a new client gets frames once it has asked for the model definitions, or this long
// after its connect, so that a client reading the reply as "the next datagram" (libmotioncapture)
// does not get a frame instead. Real Motive streams at once.
constexpr double kDescribeHoldoffS = 0.25;

// World (x along the rail, y left, z up) → Motive Y-up: X = x, Y = z, Z = −y.
std::array<float, 3> to_motive(const Vec3& p) {
  return {static_cast<float>(p.x), static_cast<float>(p.z), static_cast<float>(-p.y)};
}

// A port free on every local address, released again: the advertised DataPort in tests.
uint16_t free_udp_port(boost::asio::io_context& io) {
  udp::socket s(io, udp::endpoint(udp::v4(), 0));
  return s.local_endpoint().port();
}
}  // namespace

NatNetDevice::NatNetDevice(boost::asio::io_context& io, World& world, const SimTime& time, NatNetConfig cfg,
                           uint64_t seed)
    : io_(io),
      world_(world),
      time_(time),
      cfg_(std::move(cfg)),
      cmd_(io),
      data_(io),
      timer_(io),
      rng_(hash_seed(seed, 61)),
      marker_rng_(hash_seed(seed, 62)) {
  const auto lo = boost::asio::ip::make_address("127.0.0.1");
  cmd_.open(udp::v4());
  cmd_.bind({lo, cfg_.command_port});
  data_.open(udp::v4());
  data_.bind({lo, 0});  // never the DataPort: a same-host client must be able to bind it
  data_port_ = cfg_.data_port ? cfg_.data_port : free_udp_port(io_);
  receive();
  t0_ = time_.now();
  tick();
}

void NatNetDevice::set_silent(bool s) {
  if (silent_ && !s) {
    const double now = time_.now();
    for (auto& [_, c] : clients_) c.heard_s = now;
  }
  silent_ = s;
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

nn::ModelDef NatNetDevice::model_def() const {
  nn::RigidBodyDescription b;
  b.name = cfg_.rigid_body_name;
  b.id = cfg_.rigid_body_id;
  nn::MarkerSetDescription own{cfg_.rigid_body_name, {}}, all{"all", {}};
  for (std::size_t i = 0; i < cfg_.markers_m.size(); ++i) {
    const auto& m = cfg_.markers_m[i];
    b.markers.push_back(to_motive({m[0], m[1], m[2]}));
    b.marker_names.push_back("Marker" + std::to_string(i + 1));
    own.markers.push_back(b.marker_names.back());
    all.markers.push_back(cfg_.rigid_body_name + "_" + std::to_string(i + 1));
  }
  return {{b}, {own, all}};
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
      si.data_port = data_port_;
      // A connect subscribes its source endpoint; a repeated connect does not refresh it (only a
      // keep-alive does). Discovery comes from a socket of its own and subscribes nothing.
      if (h.id == nn::kConnect) {
        clients_.try_emplace(from, Client{now, now, false});
        if (cfg_.also_to_data_port) data_port_ips_.insert(from.address());
      }
      send_to(from, nn::encode_server_info(si), false);
      break;
    }
    case nn::kRequestModelDef:
      send_to(from, nn::encode_model_def(model_def()), false);
      if (auto it = clients_.find(from); it != clients_.end()) it->second.described = true;
      break;
    case nn::kRequestFrameOfData:
      // Polled frames come from the command socket: libNatNet tells them from the stream that way.
      // Before the first frame, the poll is answered with it.
      if (last_frame_.empty()) {
        polls_.push_back(from);
      } else {
        send_to(from, last_frame_, false);
      }
      break;
    case nn::kKeepAlive:
      if (auto it = clients_.find(from); it != clients_.end()) it->second.heard_s = now;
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

void NatNetDevice::expire(double now) {
  for (auto it = clients_.begin(); it != clients_.end();) {
    if (now - it->second.heard_s > cfg_.client_timeout_s) {
      send_to(it->first, nn::message(nn::kDisconnectByTimeout), false);
      it = clients_.erase(it);
    } else {
      ++it;
    }
  }
}

nn::Frame NatNetDevice::frame(double t_exp, double now) {
  const BodyState b = world_.body(t_exp);
  nn::Frame f;
  f.frame_number = frame_;
  f.timestamp_s = frame_ / cfg_.rate_hz;
  f.mid_exposure_ticks = ticks(t_exp);
  f.data_received_ticks = ticks(t_exp + 0.6 * cfg_.latency_s);
  f.transmit_ticks = ticks(now);
  const double s = cfg_.position_noise_m;
  const Vec3 pivot{cfg_.marker_offset_m[0], cfg_.marker_offset_m[1], cfg_.marker_offset_m[2]};
  nn::RigidBody rb;
  rb.id = cfg_.rigid_body_id;
  rb.tracked = now >= dropout_until_ && rng_.uniform() >= cfg_.untracked_probability;
  if (rb.tracked) {
    const Vec3 p = body_point(b, pivot);
    rb.pos = to_motive({p.x + s * rng_.normal(), p.y + s * rng_.normal(), p.z + s * rng_.normal()});
    // Pitch about world +y is a rotation about Motive −Z.
    rb.quat = {0.0f, 0.0f, static_cast<float>(-std::sin(b.pitch / 2)), static_cast<float>(std::cos(b.pitch / 2))};
    rb.mean_error = static_cast<float>(s);
  }
  f.bodies.push_back(rb);
  // The body's markers: its own marker set, the "all" set (the same markers: there is one asset)
  // and labelled markers. An untracked body's markers are not seen: its sets keep their size
  // with zero positions, and it has no labelled markers.
  nn::MarkerSet own{cfg_.rigid_body_name, {}};
  for (std::size_t i = 0; i < cfg_.markers_m.size(); ++i) {
    if (!rb.tracked) {
      own.markers.push_back({0, 0, 0});
      continue;
    }
    const auto& m = cfg_.markers_m[i];
    const Vec3 p = body_point(b, pivot + Vec3{m[0], m[1], m[2]}) +
                   Vec3{s * marker_rng_.normal(), s * marker_rng_.normal(), s * marker_rng_.normal()};
    own.markers.push_back(to_motive(p));
    nn::LabeledMarker lm;
    lm.id = nn::marker_id(cfg_.rigid_body_id, static_cast<int32_t>(i + 1));
    lm.pos = own.markers.back();
    lm.size = static_cast<float>(cfg_.marker_diameter_m);
    lm.params = nn::kMarkerPointCloudSolved | nn::kMarkerHasModel;
    lm.residual = static_cast<float>(s);
    f.labeled_markers.push_back(lm);
  }
  f.marker_sets = {own, {"all", own.markers}};
  return f;
}

void NatNetDevice::tick() {
  // Frame k is exposed at t0 + k/rate and transmitted `latency` later.
  const double t_exp = t0_ + frame_ / cfg_.rate_hz;
  timer_.expires_at(time_.at(t_exp + cfg_.latency_s));
  timer_.async_wait([this, t_exp](boost::system::error_code ec) {
    if (ec) return;
    const double now = time_.now();
    lag_.record(std::max(0.0, now - (t_exp + cfg_.latency_s)));
    if (!silent_) {
      expire(now);
      last_frame_ = nn::encode_frame(frame(t_exp, now));
      std::set<udp::endpoint> to;
      for (const auto& [ep, c] : clients_)
        if (c.described || now - c.connected_s >= kDescribeHoldoffS) to.insert(ep);
      for (const auto& ip : data_port_ips_) {
        const udp::endpoint ep(ip, data_port_);
        if (!clients_.count(ep)) to.insert(ep);
      }
      for (const auto& ep : to) send_to(ep, last_frame_, true);
      for (const auto& ep : polls_) send_to(ep, last_frame_, false);
      polls_.clear();
    }
    ++frame_;
    tick();
  });
}

}  // namespace rig::sim
