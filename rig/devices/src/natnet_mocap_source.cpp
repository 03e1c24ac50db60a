#include "rig/devices/natnet_mocap_source.hpp"

#include <memory>

#include "rig/core/time.hpp"
#include "rig/log/log.hpp"

namespace rig::devices {
namespace nn = protocols::natnet;
using boost::asio::ip::udp;

NatNetMocapSource::NatNetMocapSource(boost::asio::io_context& io, std::string host, uint16_t port, int32_t id)
    : io_(io), sock_(io), timer_(io), keepalive_(io), body_id_(id) {
  server_ = udp::endpoint(boost::asio::ip::make_address(host), port);
}

NatNetMocapSource::~NatNetMocapSource() {
  *alive_ = false;
  close();
}

Health NatNetMocapSource::health() const {
  if (lifecycle_ == Lifecycle::kUnconfigured) return {HealthLevel::kFaulted, "mocap: not connected"};
  if (steady_now_s() - last_frame_s_ > 0.5) return {HealthLevel::kDegraded, "mocap: no frame for more than 0.5 s"};
  return {};
}

void NatNetMocapSource::send(uint16_t id, std::string_view payload) {
  auto b = std::make_shared<std::string>(nn::message(id, payload));
  log::trace_bytes(*trace_, "tx", *b);
  sock_.async_send_to(boost::asio::buffer(*b), server_, [b](boost::system::error_code, std::size_t) {});
}

void NatNetMocapSource::connect(Done done) {
  boost::system::error_code ec;
  if (!sock_.is_open()) {
    sock_.open(udp::v4(), ec);
    if (!ec) sock_.bind(udp::endpoint(udp::v4(), 0), ec);
    if (ec) return done(Error{Errc::kPermanent, "mocap: cannot open a UDP socket: " + ec.message()});
    receive();
  }
  pending_ = std::move(done);
  have_info_ = false;
  send(nn::kConnect);
  timer_.expires_after(seconds(2.0));
  timer_.async_wait([this, alive = alive_](boost::system::error_code e) {
    if (e || !*alive || !pending_) return;
    std::exchange(pending_,
                  nullptr)(Error{Errc::kTimeout, "mocap: no server info from " + server_.address().to_string() + ":" +
                                                     std::to_string(server_.port()) + " within 2 s"});
  });
}

void NatNetMocapSource::receive() {
  sock_.async_receive_from(boost::asio::buffer(buf_), from_,
                           [this, alive = alive_](boost::system::error_code ec, std::size_t n) {
                             if (!*alive || ec == boost::asio::error::operation_aborted) return;
                             if (ec) return receive();
                             log::trace_bytes(*trace_, "rx", std::string_view(buf_.data(), n));
                             on_datagram(std::string_view(buf_.data(), n));
                             receive();
                           });
}

void NatNetMocapSource::on_datagram(std::string_view d) {
  const auto m = nn::split(d);
  if (!m) {
    ++stats_.malformed;
    return;
  }
  const auto& [h, payload] = *m;
  if (h.id == nn::kServerInfo) {
    const auto si = nn::decode_server_info(payload);
    if (!si) return;
    info_ = *si;
    have_info_ = true;
    send(nn::kRequestModelDef);
    return;
  }
  if (h.id == nn::kModelDef) {
    const auto defs = nn::decode_model_def(payload, info_.natnet_version);
    if (!defs || !pending_) return;
    timer_.cancel();
    for (const auto& b : defs->rigid_bodies)
      if (b.id == body_id_) body_name_ = b.name;
    if (body_name_.empty()) {
      std::string ids;
      for (const auto& b : defs->rigid_bodies)
        ids += (ids.empty() ? "" : ", ") + std::to_string(b.id) + " '" + b.name + "'";
      return std::exchange(pending_,
                           nullptr)(Error{Errc::kPermanent, "mocap: no rigid body with id " + std::to_string(body_id_) +
                                                                " (server has " + (ids.empty() ? "none" : ids) + ")"});
    }
    lifecycle_ = Lifecycle::kActive;
    last_frame_s_ = steady_now_s();
    keepalive();
    return std::exchange(pending_, nullptr)(ok_status());
  }
  if (h.id == nn::kFrameOfData && have_info_) {
    const auto f = nn::decode_frame(payload, info_.natnet_version);
    if (!f) {
      ++stats_.malformed;
      return;
    }
    for (const auto& rb : f->bodies) {
      if (rb.id != body_id_) continue;
      MocapSample s;
      s.frame = f->frame_number;
      s.t_exposure_s =
          static_cast<double>(f->mid_exposure_ticks) / static_cast<double>(info_.clock_hz ? info_.clock_hz : 1);
      s.host_time_s = steady_now_s();
      if (f->transmit_ticks > f->mid_exposure_ticks && info_.clock_hz)
        s.latency_s =
            static_cast<double>(f->transmit_ticks - f->mid_exposure_ticks) / static_cast<double>(info_.clock_hz);
      s.tracked = rb.tracked;
      // Motive Y-up → rig frame: x = X, y = −Z, z = Y.
      s.pos = {rb.pos[0], -rb.pos[2], rb.pos[1]};
      s.quat = {rb.quat[0], rb.quat[1], rb.quat[2], rb.quat[3]};
      ++stats_.frames;
      if (!s.tracked) ++stats_.untracked;
      last_frame_s_ = s.host_time_s;
      if (sink_) sink_(s);
    }
  }
}

void NatNetMocapSource::keepalive() {
  send(nn::kKeepAlive);
  keepalive_.expires_after(seconds(1.0));
  keepalive_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (!ec && *alive) keepalive();
  });
}

void NatNetMocapSource::close() {
  timer_.cancel();
  keepalive_.cancel();
  if (sock_.is_open()) {
    boost::system::error_code ec;
    sock_.send_to(boost::asio::buffer(nn::message(nn::kDisconnect)), server_, 0, ec);  // immediate: UDP
    sock_.close(ec);
  }
  lifecycle_ = Lifecycle::kUnconfigured;
}

}  // namespace rig::devices
