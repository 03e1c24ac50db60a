#pragma once
// The Crazyradio PA USB dongle and the Crazyflie's radio link layer, sans-I/O
// (protocols/docs/crazyradio-notes.md). Shared by rigd's radio link, its simulated dongle and
// rig-sim's Crazyflie radio.
//
// USB side: vendor control requests on EP0 configure the nRF24LU1 (channel, address, data rate,
// power, auto-retry delay and count, auto-ACK, continuous carrier); a radio packet (1..32 bytes)
// goes out on bulk EP1 OUT and its result comes back on EP1 IN as a status byte (bit 0 ACK
// received, bit 1 power detector, bits 4..7 retransmissions) followed by the ACK payload.
// Radio side (the Crazyflie's nRF51): every ACK may carry one downlink CRTP packet; with nothing
// to send the ACK is the one-byte null packet 0xF3. "Safelink" puts a one-bit sequence number
// for each direction in CRTP header bits 3 (up) and 2 (down) so that a lost ACK neither drops a
// downlink packet nor duplicates an uplink one.
// Decoders return nullopt on malformed input; nothing throws.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rig::protocols::crazyradio {

/// USB ids. The Crazyradio PA (and the Crazyradio 2.0 in its PA-compatible mode): Nordic's VID.
inline constexpr uint16_t kDongleVid = 0x1915, kDonglePid = 0x7777;
/// The Crazyflie 2.x's own USB port (CRTP over USB, cflib's usb://).
inline constexpr uint16_t kCrazyflieVid = 0x0483, kCrazyfliePid = 0x5740;
inline constexpr uint8_t kEndpointOut = 0x01, kEndpointIn = 0x81;
inline constexpr int kConfiguration = 1, kInterface = 0;
/// bmRequestType of a vendor request to the device, host to device and device to host.
inline constexpr uint8_t kVendorOut = 0x40, kVendorIn = 0xC0;

/// bRequest codes (crazyradio-firmware docs/usb_radio_protocol.md).
namespace request {
inline constexpr uint8_t kSetChannel = 0x01, kSetAddress = 0x02, kSetDataRate = 0x03, kSetPower = 0x04, kSetArd = 0x05,
                         kSetArc = 0x06, kAckEnable = 0x10, kSetContCarrier = 0x20, kScanChannels = 0x21,
                         kLaunchBootloader = 0xFF;
}

inline constexpr int kMaxChannel = 125;
inline constexpr std::size_t kMaxPacket = 32;  ///< radio payload; the dongle truncates longer OUT transfers
inline constexpr std::size_t kAddressSize = 5;
inline constexpr int kMaxArc = 15;
inline constexpr uint8_t kArdBytesFlag = 0x80;  ///< ARD given as the ACK payload length, not in 250 µs steps
inline constexpr std::size_t kInTransferSize = 64;
inline constexpr uint16_t kMinFirmwareBcd = 0x0040;  ///< 0.4: ARC settable (cflib warns below)

enum class DataRate : uint8_t { k250K = 0, k1M = 1, k2M = 2 };
enum class Power : uint8_t { kMinus18dBm = 0, kMinus12dBm = 1, kMinus6dBm = 2, k0dBm = 3 };
using Address = std::array<uint8_t, kAddressSize>;
inline constexpr Address kDefaultAddress = {0xE7, 0xE7, 0xE7, 0xE7, 0xE7};

/// A control transfer's setup stage (USB 2.0 §9.3) and its OUT data stage.
struct Setup {
  uint8_t request_type = kVendorOut;
  uint8_t request = 0;
  uint16_t value = 0, index = 0;
  std::string data;  ///< OUT data (wLength = its size)

  /// The 8 setup bytes, little-endian, then the data stage: the golden-vector form.
  std::string bytes() const;
  static std::optional<Setup> parse(std::string_view b);
  bool operator==(const Setup&) const = default;
};

Setup set_channel(int channel);
Setup set_address(const Address& a);
Setup set_data_rate(DataRate r);
Setup set_power(Power p);
Setup set_arc(int retries);
Setup set_ard_bytes(int ack_payload_bytes);
Setup set_ack_enable(bool on);
Setup set_cont_carrier(bool on);

/// radio://DEV/CHANNEL/RATE[/ADDRESS]: DEV a dongle index (0 = the first found) or its USB serial;
/// RATE 250K, 1M or 2M; ADDRESS 1..10 hex digits, left-padded with zeros (cflib's reading).
struct Uri {
  int index = 0;       ///< used when serial is empty
  std::string serial;  ///< upper case
  int channel = 2;
  DataRate rate = DataRate::k2M;
  Address address = kDefaultAddress;
  std::string to_string() const;
};
/// nullopt with `why` set ("channel must be 0..125, not 130").
std::optional<Uri> parse_uri(std::string_view s, std::string* why = nullptr);
std::string_view rate_name(DataRate r);

/// The configuration a link sends on open, in order: cflib's reset to power-up settings plus
/// the link's channel, rate and address (data rate, channel, carrier off, address, 0 dBm, ARC,
/// ARD for 32-byte ACKs, auto-ACK on).
std::vector<Setup> configure(const Uri& u, int arc);

/// The EP1 IN transfer: status byte and ACK payload.
struct Ack {
  bool ack = false;
  bool power_detector = false;  ///< received power above about -64 dBm (the nRF24's RPD)
  int retries = 0;              ///< retransmissions before the ACK (0..15)
  std::string payload;          ///< up to 32 bytes; empty without an ACK
  std::string bytes() const;
  /// nullopt for an empty transfer. The firmware sends status 0 (no retry count) without an ACK.
  static std::optional<Ack> parse(std::string_view in);
};

/// Radio-level packets of the Crazyflie link layer (CRTP port 15 with both channel bits set).
namespace link {
inline constexpr uint8_t kPollPacket = 0xFF;     ///< the null uplink a host sends to pull downlink data
inline constexpr uint8_t kNullAckHeader = 0xF3;  ///< the nRF's empty ACK (plus its down bit)
inline constexpr uint8_t kSafelinkCommand = 0x05;
inline constexpr uint8_t kUpBit = 0x08, kDownBit = 0x04, kSequenceMask = kUpBit | kDownBit;
/// Header bits that mark a link-layer packet rather than CRTP for the application.
constexpr bool is_link_layer(uint8_t header) {
  return (header & 0xF3) == 0xF3;
}
/// The packet that turns safelink on; the Crazyflie echoes it as the ACK payload.
std::string safelink_enable();
bool is_safelink_echo(std::string_view payload);
}  // namespace link

/// The host's half of safelink (cflib's radio driver): stamp() marks each uplink attempt with
/// the current bits; after an ACK, accept() says whether its payload is a new downlink packet
/// and advances the bits. Resending the same packet after a missing ACK keeps its bits, so the
/// Crazyflie drops the duplicate.
class HostSafelink {
 public:
  void start() { up_ = down_ = 0; }  ///< after the Crazyflie echoed safelink_enable()
  std::string stamp(std::string packet) const;
  /// For an ACK (a.ack): true when a.payload is a downlink packet not seen before.
  bool accept(const Ack& a);

 private:
  int up_ = 0, down_ = 0;
};

/// The Crazyflie's half (the nRF51's ESB receiver in PRX mode), for simulators: per received
/// uplink, whether it is new (safelink drops a resent one) and which payload its ACK carries.
/// A downlink packet stays queued until the host's next uplink shows it arrived (safelink's down
/// bit; without safelink any next uplink does); the ACK of a resent uplink repeats the last
/// payload. With nothing queued the ACK is the null packet 0xF3 with the down bit.
class CrazyflieEsb {
 public:
  explicit CrazyflieEsb(std::size_t queue_limit) : limit_(queue_limit) {}
  /// A downlink CRTP packet from the firmware; false (dropped) when the queue is full.
  bool queue(std::string packet);
  struct Reply {
    std::optional<std::string> uplink;  ///< a new uplink for the firmware (polls too, not safelink)
    std::string ack_payload;
  };
  Reply on_uplink(std::string_view packet);
  std::size_t queued() const { return txq_.size(); }
  bool safelink() const { return safelink_; }

 private:
  std::string next_payload(bool advance);
  std::size_t limit_;
  std::vector<std::string> txq_;  ///< front first
  std::string service_;           ///< the safelink echo, sent before queued packets
  std::string last_;              ///< the last ACK payload, for a resent uplink
  bool last_was_queued_ = false;  ///< last_ came from txq_ (popped once the host has it)
  bool safelink_ = false;
  int up_ = 1, down_ = 1;
};

/// The simulated air between a simulated dongle and rig-sim's Crazyflie radio: not a Bitcraze
/// format (nothing real speaks it), one UDP datagram per radio attempt. The dongle's auto-retry
/// and status byte are computed on the dongle side from these attempts, as the nRF24LU1 does.
namespace air {
inline constexpr char kUplinkTag = 'U', kDownlinkTag = 'D';
struct Uplink {
  uint32_t seq = 0;  ///< echoed in the downlink, so a late answer to an older attempt is ignored
  uint8_t channel = 2;
  DataRate rate = DataRate::k2M;
  Address address = kDefaultAddress;
  std::string packet;  ///< 1..32 bytes
  std::string bytes() const;
  static std::optional<Uplink> parse(std::string_view b);
};
struct Downlink {
  uint32_t seq = 0;
  bool acked = false;           ///< the Crazyflie heard the packet and its ACK came back
  bool power_detector = false;  ///< received power above the nRF24's RPD threshold
  std::string payload;          ///< the ACK payload when acked
  std::string bytes() const;
  static std::optional<Downlink> parse(std::string_view b);
};
}  // namespace air

}  // namespace rig::protocols::crazyradio
