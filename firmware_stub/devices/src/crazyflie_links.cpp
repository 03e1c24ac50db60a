// The Crazyflie's links: UDP (cflib udp://, simulators), its radio on the simulated air (the
// Crazyradio code path) and CPX over UART (cflib serial://).
#include <memory>

#include "sim/devices/crazyflie_device.hpp"

namespace rig::sim {
namespace crtp = protocols::crtp;
using boost::asio::ip::udp;

CrazyflieUdp::CrazyflieUdp(boost::asio::io_context& io, Crazyflie& cf, uint16_t port) : cf_(cf), sock_(io) {
  sock_.open(udp::v4());
  sock_.bind({boost::asio::ip::make_address("127.0.0.1"), port});
  receive();
}

void CrazyflieUdp::receive() {
  sock_.async_receive_from(boost::asio::buffer(buf_), from_, [this](boost::system::error_code ec, std::size_t n) {
    if (ec == boost::asio::error::operation_aborted) return;
    if (!ec && n > 0) {
      peer_ = from_;  // replies go to the last peer, as CrazySim and the sim drivers do
      const std::string_view d(buf_.data(), n);
      if (n == 1 && static_cast<uint8_t>(d[0]) == 0xFF) {
        // cflib's scan: any reply within 0.1 s counts.
        auto b = std::make_shared<std::string>("\xff");
        sock_.async_send_to(boost::asio::buffer(*b), peer_, [b](boost::system::error_code, std::size_t) {});
      } else if (auto p = crtp::parse(d)) {
        cf_.receive(*p, [this, to = peer_](const crtp::Packet& r) {
          auto b = std::make_shared<std::string>(r.bytes());
          sock_.async_send_to(boost::asio::buffer(*b), to, [b](boost::system::error_code, std::size_t) {});
        });
      }
    }
    receive();
  });
}

CrazyflieRadio::CrazyflieRadio(boost::asio::io_context& io, Crazyflie& cf, CrazyflieRadioConfig cfg, uint64_t seed)
    : cf_(cf), cfg_(std::move(cfg)), rng_(seed ^ 0x7261646961ull), esb_(cfg_.queue_limit), sock_(io) {
  sock_.open(udp::v4());
  sock_.bind({boost::asio::ip::make_address("127.0.0.1"), cfg_.port});
  receive();
}

void CrazyflieRadio::receive() {
  sock_.async_receive_from(boost::asio::buffer(buf_), from_, [this](boost::system::error_code ec, std::size_t n) {
    if (ec == boost::asio::error::operation_aborted) return;
    if (!ec) {
      if (auto u = protocols::crazyradio::air::Uplink::parse(std::string_view(buf_.data(), n))) on_uplink(*u);
    }
    receive();
  });
}

void CrazyflieRadio::on_uplink(const protocols::crazyradio::air::Uplink& u) {
  ++stats_.uplinks;
  protocols::crazyradio::air::Downlink d;
  d.seq = u.seq;
  const auto& t = cfg_.tuned;
  const bool tuned = u.channel == t.channel && u.rate == t.rate && u.address == t.address;
  if (!tuned) ++stats_.mistuned;
  if (tuned && !cf_.radio_silent() && !lost()) {
    ++stats_.heard;
    auto reply = esb_.on_uplink(u.packet);
    if (reply.uplink) {
      if (auto p = crtp::parse(*reply.uplink)) {
        cf_.receive(*p, [this](const crtp::Packet& r) {
          if (!esb_.queue(r.bytes())) ++stats_.downlink_dropped;
        });
      }
    }
    if (!lost()) {
      ++stats_.acks;
      d.acked = true;
      d.power_detector = true;  // a bench: the dongle is a metre away
      d.payload = std::move(reply.ack_payload);
    }
  }
  auto b = std::make_shared<std::string>(d.bytes());
  sock_.async_send_to(boost::asio::buffer(*b), from_, [b](boost::system::error_code, std::size_t) {});
}

CrazyflieCpx::CrazyflieCpx(boost::asio::io_context& io, Crazyflie& cf, std::string link)
    : cf_(cf), pty_(io, std::move(link), 576000), sync_timer_(io) {
  pty_.start([this](std::string_view b) { on_bytes(b); });
  sync_tick();
}

void CrazyflieCpx::sync_tick() {
  // Until the host answers, the firmware offers a clear-to-send token every 100 ms.
  if (synced_) return;
  pty_.write(crtp::cpx::cts());
  sync_timer_.expires_after(std::chrono::milliseconds(100));
  sync_timer_.async_wait([this](boost::system::error_code ec) {
    if (!ec) sync_tick();
  });
}

void CrazyflieCpx::on_bytes(std::string_view b) {
  dec_.feed(b);
  while (auto it = dec_.poll()) {
    if (it->cts) {
      synced_ = true;
      host_ready_ = true;
      flush();
      continue;
    }
    const auto& m = it->message;
    pty_.write(crtp::cpx::cts());                                    // ready for the host's next packet
    if (m.function != crtp::cpx::kCrtp || m.data.empty()) continue;  // SYSTEM: bridge on, client connected
    if (auto p = crtp::parse(m.data)) {
      cf_.receive(*p, [this](const crtp::Packet& r) {
        out_.push_back(crtp::cpx::encode({crtp::cpx::kStm32, crtp::cpx::kHost, crtp::cpx::kCrtp, true, r.bytes()}));
        flush();
      });
    }
  }
}

void CrazyflieCpx::flush() {
  if (!host_ready_ || out_.empty()) return;
  host_ready_ = false;  // one packet per clear-to-send from the host
  pty_.write(std::move(out_.front()));
  out_.pop_front();
}

}  // namespace rig::sim
