// The simulated Crazyradio PA: the dongle firmware's behaviour (crazyradio-firmware main.c, as
// protocols/docs/crazyradio-notes.md summarises it) with its radio replaced by UDP datagrams to
// rig-sim's Crazyflie radio, one per attempt (protocols::crazyradio::air). What the firmware
// does, this does: vendor requests change the radio state at once; a bad address length or an
// unknown request stalls; a channel above 125 is ignored; OUT data beyond 32 bytes is cut; an
// attempt without an ACK is retried ARC times, then the IN transfer is the status byte 0; with
// continuous carrier on or auto-ACK off no IN transfer comes, so the host's read times out.
#include <cstdio>

#include <boost/asio/ip/udp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>

#include "rig/core/time.hpp"
#include "rig/devices/radio_dongle.hpp"

namespace rig::devices {
namespace cr = protocols::crazyradio;
namespace asio = boost::asio;
using asio::ip::udp;

namespace {

constexpr uint16_t kFirmwareBcd = 0x0051;                       // the stored firmware's bcdDevice
constexpr auto kAttemptWait = std::chrono::milliseconds(250);   // rig-sim's answer to one attempt
constexpr auto kHostTimeout = std::chrono::milliseconds(1000);  // cflib's USB read timeout
// The fastest a real dongle turns a packet round (USB full-speed frames): without it the link
// would poll rig-sim as fast as loopback UDP goes.
constexpr double kMinTransferS = 0.001;

class SimulatedDongle final : public RadioDongle {
 public:
  SimulatedDongle(asio::io_context& io, const std::string& host, uint16_t port)
      : io_(io), sock_(io), peer_(asio::ip::make_address(host), port), attempt_timer_(io), done_timer_(io) {}
  ~SimulatedDongle() override {
    *alive_ = false;
    close();
  }

  Result<DongleInfo> open() override {
    boost::system::error_code ec;
    sock_.open(udp::v4(), ec);
    if (!ec) sock_.connect(peer_, ec);
    if (ec) return Error{Errc::kPermanent, "simulated Crazyradio: UDP socket: " + ec.message()};
    receive();
    return DongleInfo{"simulated Crazyradio PA 0.51 (air at " + peer_.address().to_string() + ":" +
                          std::to_string(peer_.port()) + ")",
                      "SIM0", kFirmwareBcd};
  }

  void control(cr::Setup s, Done done) override {
    Status st = apply(s);
    asio::post(io_, [alive = alive_, done = std::move(done), st = std::move(st)] {
      if (*alive) done(st);
    });
  }

  void transfer(std::string packet, InDone done) override {
    in_done_ = std::move(done);
    started_s_ = steady_now_s();
    if (cont_carrier_ || bootloader_ || !ack_enable_) {
      // The firmware never arms EP1 IN for this packet: the host's read times out.
      finish_after(kHostTimeout, Error{Errc::kTimeout, "radio ACK in: no IN transfer within 1 s"});
      return;
    }
    if (packet.size() > cr::kMaxPacket) packet.resize(cr::kMaxPacket);
    packet_ = std::move(packet);
    attempt_ = 0;
    send_attempt();
  }

  void close() override {
    boost::system::error_code ec;
    sock_.close(ec);
    attempt_timer_.cancel();
    done_timer_.cancel();
    in_done_ = nullptr;
  }

 private:
  Status apply(const cr::Setup& s) {
    namespace rq = cr::request;
    const auto stall = [&](const char* why) {
      char b[96];
      std::snprintf(b, sizeof b, "control request 0x%02x: stalled (%s)", s.request, why);
      return Error{Errc::kRejected, b};
    };
    if (s.request_type != cr::kVendorOut) return stall("not a vendor OUT request");
    switch (s.request) {
      case rq::kSetChannel:
        if (s.value <= cr::kMaxChannel) channel_ = static_cast<uint8_t>(s.value);
        return ok_status();
      case rq::kSetAddress:
        if (s.data.size() != cr::kAddressSize) return stall("an address is 5 bytes");
        std::copy(s.data.begin(), s.data.end(), address_.begin());
        return ok_status();
      case rq::kSetDataRate:
        if (s.value <= static_cast<uint16_t>(cr::DataRate::k2M)) rate_ = static_cast<cr::DataRate>(s.value);
        return ok_status();
      case rq::kSetPower:
      case rq::kSetArd:
        return ok_status();  // no effect on a simulated air
      case rq::kSetArc:
        arc_ = s.value & cr::kMaxArc;
        return ok_status();
      case rq::kAckEnable:
        ack_enable_ = s.value != 0;
        return ok_status();
      case rq::kSetContCarrier:
        cont_carrier_ = s.value != 0;
        return ok_status();
      case rq::kLaunchBootloader:
        bootloader_ = true;
        return ok_status();
      default:
        return stall("not a request this dongle knows");
    }
  }

  void send_attempt() {
    cr::air::Uplink u{++seq_, channel_, rate_, address_, packet_};
    auto b = std::make_shared<std::string>(u.bytes());
    sock_.async_send(asio::buffer(*b), [b](boost::system::error_code, std::size_t) {});
    attempt_timer_.expires_after(kAttemptWait);
    attempt_timer_.async_wait([this, alive = alive_, seq = seq_](boost::system::error_code ec) {
      if (!ec && *alive && seq == seq_) attempt_failed(false);
    });
  }

  void attempt_failed(bool power_detector) {
    if (!in_done_) return;
    if (attempt_++ < arc_) return send_attempt();
    attempt_timer_.cancel();
    ++seq_;  // an answer to an abandoned attempt is ignored
    cr::Ack none;
    none.power_detector = power_detector;
    finish(none.bytes());
  }

  void on_downlink(const cr::air::Downlink& d) {
    if (!in_done_ || d.seq != seq_) return;  // late: an attempt already given up
    attempt_timer_.cancel();
    if (!d.acked) return attempt_failed(d.power_detector);
    cr::Ack a{true, d.power_detector, attempt_, d.payload};
    finish(a.bytes());
  }

  void finish(std::string in) {
    const double left = kMinTransferS - (steady_now_s() - started_s_);
    const auto wait = std::chrono::microseconds(left > 0 ? static_cast<int64_t>(left * 1e6) : 0);
    finish_after(wait, Result<std::string>(std::move(in)));
  }

  template <class Dur>
  void finish_after(Dur wait, Result<std::string> r) {
    done_timer_.expires_after(wait);
    done_timer_.async_wait([this, alive = alive_, r = std::move(r)](boost::system::error_code ec) {
      if (ec || !*alive || !in_done_) return;
      auto done = std::exchange(in_done_, nullptr);
      done(r);
    });
  }

  void receive() {
    sock_.async_receive(asio::buffer(buf_), [this, alive = alive_](boost::system::error_code ec, std::size_t n) {
      if (!*alive || ec == asio::error::operation_aborted || !sock_.is_open()) return;
      if (ec == asio::error::connection_refused) {
        // Nobody at the other end of the air: this attempt is lost, as with no Crazyflie on.
        if (in_done_) {
          attempt_timer_.cancel();
          attempt_failed(false);
        }
      } else if (!ec) {
        if (auto d = cr::air::Downlink::parse(std::string_view(buf_.data(), n))) on_downlink(*d);
      }
      receive();
    });
  }

  asio::io_context& io_;
  udp::socket sock_;
  udp::endpoint peer_;
  asio::steady_timer attempt_timer_, done_timer_;
  std::array<char, 128> buf_{};
  // The dongle's radio state, at the firmware's power-up values.
  uint8_t channel_ = 2;
  cr::DataRate rate_ = cr::DataRate::k2M;
  cr::Address address_ = cr::kDefaultAddress;
  int arc_ = 3;
  bool ack_enable_ = true, cont_carrier_ = false, bootloader_ = false;
  // The transfer in progress.
  InDone in_done_;
  std::string packet_;
  int attempt_ = 0;
  uint32_t seq_ = 0;
  double started_s_ = 0;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace

std::unique_ptr<RadioDongle> make_simulated_dongle(asio::io_context& io, const std::string& host, uint16_t port) {
  return std::make_unique<SimulatedDongle>(io, host, port);
}

}  // namespace rig::devices
