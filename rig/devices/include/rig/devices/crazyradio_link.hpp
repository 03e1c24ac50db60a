#pragma once
// CRTP over a Crazyradio (radio://DEV/CHANNEL/RATE[/ADDRESS]), the way cflib's radio driver
// runs the dongle (protocols/docs/crazyradio-notes.md): on open the dongle is reset to its
// power-up settings and tuned to the URI, then safelink is negotiated (up to 10 tries; without
// it the link still works, with the duplicates safelink would have removed). The dongle is a
// half-duplex pump: one packet out, its ACK in. Uplink packets wait in a bounded queue (the
// oldest is dropped when it is full, so a stalled link carries the newest setpoints, not stale
// ones) and a packet is resent until it is ACKed; with nothing to send a null packet polls the
// Crazyflie for downlink data, at once while data flows and every 10 ms after 10 empty ACKs
// (cflib's back-off); after 10 transfers without an ACK every 10 ms as well.
//
// Errors (CrtpLink's contract): open() fails Permanent when the dongle cannot be opened; a
// configuration request refused, a USB error, or 100 transfers in a row without an ACK (cflib's
// "Too many packets lost") go to on_problem; the link keeps pumping, so a Crazyflie switched
// back on is found again. Threading: the io_context's thread only.

#include <array>
#include <deque>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/crazyradio.hpp"
#include "rig/devices/crtp_link.hpp"
#include "rig/devices/radio_dongle.hpp"

namespace rig::devices {

class CrazyradioLink final : public CrtpLink {
 public:
  static constexpr std::size_t kQueueLimit = 16;
  static constexpr int kArc = 3;                  ///< cflib's _nr_of_arc_retries
  static constexpr int kSafelinkTries = 10;       ///< cflib tries this often before going without
  static constexpr uint64_t kLostProblem = 100;   ///< cflib's _nr_of_retries before "Too many packets lost"
  static constexpr int kEmptyBeforeBackoff = 10;  ///< empty ACKs in a row before polling slows down
  static constexpr int kLostBeforeBackoff = 10;   ///< transfers without ACK before resending slows down
  static constexpr double kBackoffS = 0.010;

  CrazyradioLink(boost::asio::io_context& io, protocols::crazyradio::Uri uri, std::unique_ptr<RadioDongle> dongle);
  ~CrazyradioLink() override;

  Status open(OnPacket on_packet, OnProblem on_problem) override;
  void send(const protocols::crtp::Packet& p) override;
  void close() override;
  bool is_open() const override { return open_; }
  std::optional<LinkQuality> quality() const override { return quality_; }

 private:
  void configure(std::size_t step);
  void pump();
  void transfer(std::string packet, bool from_queue);
  void on_in(Result<std::string> in, bool from_queue);
  void on_ack(const protocols::crazyradio::Ack& a, bool from_queue);
  void problem(Error e);
  void wait_then_pump();
  void count_outcome(bool acked);

  boost::asio::io_context& io_;
  protocols::crazyradio::Uri uri_;
  std::unique_ptr<RadioDongle> dongle_;
  boost::asio::steady_timer backoff_;
  OnPacket on_packet_;
  OnProblem on_problem_;
  std::deque<std::string> queue_;  ///< uplink CRTP packets, oldest first; front is in flight
  protocols::crazyradio::HostSafelink safelink_;
  enum class Phase { kClosed, kConfiguring, kSafelink, kRunning } phase_ = Phase::kClosed;
  bool open_ = false, busy_ = false, waiting_ = false;
  int safelink_tries_ = 0, empty_in_a_row_ = 0;
  LinkQuality quality_;
  std::array<bool, LinkQuality::kRecentTransfers> outcomes_{};  ///< ring of the recent transfers' ACKs
  uint32_t outcome_next_ = 0, recent_acked_ = 0;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
  std::shared_ptr<spdlog::logger> trace_;
};

}  // namespace rig::devices
