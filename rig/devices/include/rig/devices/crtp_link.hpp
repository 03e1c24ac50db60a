#pragma once
// The packet seam under CrtpDrone: how CRTP packets reach the Crazyflie. The drone's logic (TOCs,
// parameters, log blocks, setpoints, e-stop) is the same whatever carries the packets, so the
// seam is the link, not the drone: UDP today (rig-sim, or a UDP bridge), and the Crazyradio PA
// over USB on a real bench next. Links are lossy: a packet may vanish, and CrtpDrone resends
// idempotent requests.
//
// Contract: open() returns its errors (Permanent: cannot open); afterwards every packet received
// goes to on_packet, and trouble that does not close the link (nothing listening yet, a radio
// glitch) to on_problem, which may fire more than once. send() never blocks and never reports:
// a packet that cannot go out is lost like one the air ate. close() is silent.
// Threading: the io_context's thread only; callbacks never run inside open(), send() or close().

#include <array>
#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>

#include "protocols/crtp.hpp"
#include "rig/core/result.hpp"
#include "rig/log/log.hpp"

namespace rig::devices {

class CrtpLink {
 public:
  using OnPacket = std::function<void(const protocols::crtp::Packet&)>;
  using OnProblem = std::function<void(const Error&)>;

  virtual ~CrtpLink() = default;
  virtual Status open(OnPacket on_packet, OnProblem on_problem) = 0;
  virtual void send(const protocols::crtp::Packet& p) = 0;
  virtual void close() = 0;
  virtual bool is_open() const = 0;
};

/// CRTP over UDP: one packet per datagram, to and from one peer.
class UdpCrtpLink final : public CrtpLink {
 public:
  UdpCrtpLink(boost::asio::io_context& io, const std::string& host, uint16_t port);
  ~UdpCrtpLink() override;

  Status open(OnPacket on_packet, OnProblem on_problem) override;
  void send(const protocols::crtp::Packet& p) override;
  void close() override;
  bool is_open() const override { return sock_.is_open(); }

 private:
  void receive();

  boost::asio::ip::udp::socket sock_;
  boost::asio::ip::udp::endpoint peer_;
  std::array<char, 64> buf_{};
  OnPacket on_packet_;
  OnProblem on_problem_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
  std::shared_ptr<spdlog::logger> trace_;  // "crazyflie": every datagram in hex at trace level
};

}  // namespace rig::devices
