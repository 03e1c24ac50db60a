#pragma once
// The packet seam under CrtpDrone: how CRTP packets reach the Crazyflie. The drone's logic (TOCs,
// parameters, log blocks, setpoints, e-stop) is the same whatever carries the packets, so the
// seam is the link, not the drone: UDP (rig-sim, or a UDP bridge) and the Crazyradio over USB
// (crazyradio_link.hpp). Links are lossy: a packet may vanish, and CrtpDrone resends idempotent
// requests.
//
// Contract: open() returns its errors (Permanent: cannot open); afterwards every packet received
// goes to on_packet, and trouble that does not close the link (nothing listening yet, a radio
// glitch) to on_problem, which may fire more than once. send() never blocks and never reports:
// a packet that cannot go out is lost like one the air ate. close() is silent.
// Threading: the io_context's thread only; callbacks never run inside open(), send() or close().

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>

#include "protocols/crtp.hpp"
#include "rig/core/result.hpp"
#include "rig/log/log.hpp"

namespace rig::devices {

/// How a radio link is doing, for health and /metrics (counts since open).
struct LinkQuality {
  std::string uri;
  std::string dongle;           ///< the dongle's description
  uint64_t transfers = 0;       ///< packets sent to the dongle (data and polls, resends included)
  uint64_t acked = 0;           ///< of those, answered by the Crazyflie's ACK
  uint64_t retries = 0;         ///< the dongle's retransmissions, summed over ACKed packets
  uint64_t power_detected = 0;  ///< ACKs with the power-detector bit (signal above about -64 dBm)
  uint64_t dropped = 0;         ///< uplink packets dropped because the queue was full
  uint64_t lost_in_a_row = 0;   ///< transfers without an ACK since the last ACK
  uint32_t recent = 0;          ///< transfers in the recent window (up to kRecentTransfers)
  double recent_ack_rate = 1;   ///< ACKed share of those: the link's quality now
  static constexpr uint32_t kRecentTransfers = 200;
  bool safelink = false;  ///< the Crazyflie runs safelink (no duplicates, no lost downlink)
  double ack_rate() const { return transfers ? static_cast<double>(acked) / static_cast<double>(transfers) : 0; }
};

class CrtpLink {
 public:
  using OnPacket = std::function<void(const protocols::crtp::Packet&)>;
  using OnProblem = std::function<void(const Error&)>;

  virtual ~CrtpLink() = default;
  virtual Status open(OnPacket on_packet, OnProblem on_problem) = 0;
  virtual void send(const protocols::crtp::Packet& p) = 0;
  virtual void close() = 0;
  virtual bool is_open() const = 0;
  /// Radio links report their quality; UDP has none.
  virtual std::optional<LinkQuality> quality() const { return std::nullopt; }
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

/// The link a bench names: udp://host:port (or a bare host:port), or radio://… through a real Crazyradio, or through
/// the simulated dongle when `simulated_air` (host:port of rig-sim's Crazyflie radio) is given.
/// InvalidArgument for any other URI, naming it.
Result<std::unique_ptr<CrtpLink>> make_crtp_link(boost::asio::io_context& io, const std::string& uri,
                                                 const std::string& simulated_air = "");

}  // namespace rig::devices
