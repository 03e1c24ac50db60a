#include "protocols/crazyradio.hpp"

#include <cctype>
#include <charconv>
#include <utility>

namespace rig::protocols::crazyradio {
namespace {

Setup vendor(uint8_t request, uint16_t value, std::string data = {}) {
  return Setup{kVendorOut, request, value, 0, std::move(data)};
}

void put16(std::string& s, uint16_t v) {
  s.push_back(static_cast<char>(v & 0xFF));
  s.push_back(static_cast<char>(v >> 8));
}

uint16_t get16(std::string_view b, std::size_t at) {
  return static_cast<uint16_t>(static_cast<uint8_t>(b[at]) | static_cast<uint8_t>(b[at + 1]) << 8);
}

std::optional<int> whole(std::string_view s) {
  int v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || p != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

std::optional<Uri> fail(std::string* why, std::string msg) {
  if (why) *why = std::move(msg);
  return std::nullopt;
}

bool parse_address(std::string_view hex, Address& out) {
  if (hex.empty() || hex.size() > 2 * kAddressSize) return false;
  std::string padded(2 * kAddressSize - hex.size(), '0');
  padded += hex;
  for (std::size_t i = 0; i < kAddressSize; ++i) {
    unsigned v = 0;
    const char* b = padded.data() + 2 * i;
    const auto [p, ec] = std::from_chars(b, b + 2, v, 16);
    if (ec != std::errc{} || p != b + 2) return false;
    out[i] = static_cast<uint8_t>(v);
  }
  return true;
}

}  // namespace

std::string Setup::bytes() const {
  std::string s;
  s.push_back(static_cast<char>(request_type));
  s.push_back(static_cast<char>(request));
  put16(s, value);
  put16(s, index);
  put16(s, static_cast<uint16_t>(data.size()));
  return s + data;
}

std::optional<Setup> Setup::parse(std::string_view b) {
  if (b.size() < 8) return std::nullopt;
  Setup s{static_cast<uint8_t>(b[0]), static_cast<uint8_t>(b[1]), get16(b, 2), get16(b, 4), {}};
  const uint16_t length = get16(b, 6);
  const bool out = (s.request_type & 0x80) == 0;
  if (out && b.size() != 8u + length) return std::nullopt;
  if (!out && b.size() != 8) return std::nullopt;
  if (out) s.data = std::string(b.substr(8));
  return s;
}

Setup set_channel(int channel) {
  return vendor(request::kSetChannel, static_cast<uint16_t>(channel));
}
Setup set_address(const Address& a) {
  return vendor(request::kSetAddress, 0, std::string(reinterpret_cast<const char*>(a.data()), a.size()));
}
Setup set_data_rate(DataRate r) {
  return vendor(request::kSetDataRate, static_cast<uint16_t>(r));
}
Setup set_power(Power p) {
  return vendor(request::kSetPower, static_cast<uint16_t>(p));
}
Setup set_arc(int retries) {
  return vendor(request::kSetArc, static_cast<uint16_t>(retries));
}
Setup set_ard_bytes(int n) {
  return vendor(request::kSetArd, static_cast<uint16_t>(kArdBytesFlag | n));
}
Setup set_ack_enable(bool on) {
  return vendor(request::kAckEnable, on ? 1 : 0);
}
Setup set_cont_carrier(bool on) {
  return vendor(request::kSetContCarrier, on ? 1 : 0);
}

std::string_view rate_name(DataRate r) {
  switch (r) {
    case DataRate::k250K:
      return "250K";
    case DataRate::k1M:
      return "1M";
    case DataRate::k2M:
      break;
  }
  return "2M";
}

std::string Uri::to_string() const {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string s = "radio://" + (serial.empty() ? std::to_string(index) : serial) + "/" + std::to_string(channel) + "/" +
                  std::string(rate_name(rate)) + "/";
  for (uint8_t b : address) {
    s.push_back(kHex[b >> 4]);
    s.push_back(kHex[b & 0xF]);
  }
  return s;
}

std::optional<Uri> parse_uri(std::string_view s, std::string* why) {
  constexpr std::string_view kScheme = "radio://";
  if (s.substr(0, kScheme.size()) != kScheme) return fail(why, "must start with radio://");
  s.remove_prefix(kScheme.size());
  std::vector<std::string_view> parts;
  while (!s.empty()) {
    const auto slash = s.find('/');
    parts.push_back(s.substr(0, slash));
    s = slash == std::string_view::npos ? std::string_view{} : s.substr(slash + 1);
  }
  if (parts.size() < 3 || parts.size() > 4)
    return fail(why, "must be radio://DEV/CHANNEL/RATE[/ADDRESS], e.g. radio://0/80/2M/E7E7E7E7E7");
  Uri u;
  if (auto i = whole(parts[0]); i && *i >= 0 && *i < 256) {
    u.index = *i;
  } else if (!parts[0].empty() && parts[0].size() <= 64) {
    for (char c : parts[0]) u.serial.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  } else {
    return fail(why, "DEV must be a dongle index or its USB serial, not '" + std::string(parts[0]) + "'");
  }
  const auto ch = whole(parts[1]);
  if (!ch || *ch < 0 || *ch > kMaxChannel)
    return fail(why, "channel must be 0..125, not '" + std::string(parts[1]) + "'");
  u.channel = *ch;
  if (parts[2] == "250K") {
    u.rate = DataRate::k250K;
  } else if (parts[2] == "1M") {
    u.rate = DataRate::k1M;
  } else if (parts[2] == "2M") {
    u.rate = DataRate::k2M;
  } else {
    return fail(why, "rate must be 250K, 1M or 2M, not '" + std::string(parts[2]) + "'");
  }
  if (parts.size() == 4 && !parse_address(parts[3], u.address))
    return fail(why, "address must be 1..10 hex digits, not '" + std::string(parts[3]) + "'");
  return u;
}

std::vector<Setup> configure(const Uri& u, int arc) {
  return {set_data_rate(u.rate),   set_channel(u.channel), set_cont_carrier(false), set_address(u.address),
          set_power(Power::k0dBm), set_arc(arc),           set_ard_bytes(32),       set_ack_enable(true)};
}

std::string Ack::bytes() const {
  uint8_t status = 0;
  if (ack) status = static_cast<uint8_t>(1 | (power_detector ? 2 : 0) | (retries & 0xF) << 4);
  return std::string(1, static_cast<char>(status)) + (ack ? payload : std::string{});
}

std::optional<Ack> Ack::parse(std::string_view in) {
  if (in.empty()) return std::nullopt;
  const auto status = static_cast<uint8_t>(in[0]);
  Ack a;
  a.ack = (status & 0x01) != 0;
  a.power_detector = (status & 0x02) != 0;
  a.retries = status >> 4;
  if (a.ack) a.payload = std::string(in.substr(1, kMaxPacket));
  return a;
}

namespace link {
std::string safelink_enable() {
  return std::string{char(kPollPacket), char(kSafelinkCommand), char(1)};
}
bool is_safelink_echo(std::string_view p) {
  return p == safelink_enable();
}
}  // namespace link

std::string HostSafelink::stamp(std::string packet) const {
  if (packet.empty()) return packet;
  auto h = static_cast<uint8_t>(packet[0]);
  h = static_cast<uint8_t>((h & ~link::kSequenceMask) | up_ << 3 | down_ << 2);
  packet[0] = static_cast<char>(h);
  return packet;
}

bool HostSafelink::accept(const Ack& a) {
  if (!a.ack) return false;
  bool fresh = false;
  if (!a.payload.empty() && (static_cast<uint8_t>(a.payload[0]) & link::kDownBit) == (down_ << 2)) {
    fresh = true;
    down_ = 1 - down_;
  }
  up_ = 1 - up_;
  return fresh;
}

bool CrazyflieEsb::queue(std::string packet) {
  if (txq_.size() >= limit_ || packet.empty() || packet.size() > kMaxPacket) return false;
  txq_.push_back(std::move(packet));
  return true;
}

CrazyflieEsb::Reply CrazyflieEsb::on_uplink(std::string_view p) {
  Reply r;
  if (p.empty()) return r;
  const auto h = static_cast<uint8_t>(p[0]);
  if (p.size() == 3 && link::is_link_layer(h) && static_cast<uint8_t>(p[1]) == link::kSafelinkCommand) {
    safelink_ = p[2] != 0;
    service_ = std::string(p);
    r.ack_payload = next_payload(true);
    up_ = down_ = 1;  // after the echo is chosen, as the firmware resets them
    return r;
  }
  const bool fresh = !safelink_ || (h & link::kUpBit) != (up_ << 3);
  const bool advance = !safelink_ || (h & link::kDownBit) != (down_ << 2);
  if (fresh) {
    up_ = 1 - up_;
    r.uplink = std::string(p);  // polls too: the firmware counts them as link activity
  }
  if (advance) down_ = 1 - down_;
  r.ack_payload = next_payload(advance);
  return r;
}

std::string CrazyflieEsb::next_payload(bool advance) {
  if (!advance) return last_;
  if (last_was_queued_ && !txq_.empty()) txq_.erase(txq_.begin());
  last_was_queued_ = false;
  if (!service_.empty()) {
    last_ = std::exchange(service_, {});
  } else if (!txq_.empty()) {
    auto& front = txq_.front();
    if (safelink_) front[0] = static_cast<char>((static_cast<uint8_t>(front[0]) & 0xF3) | down_ << 2);
    last_ = front;
    last_was_queued_ = true;
  } else {
    last_ = std::string(1, static_cast<char>(link::kNullAckHeader | down_ << 2));
  }
  return last_;
}

namespace air {
namespace {
void put32(std::string& s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>(v >> (8 * i) & 0xFF));
}
uint32_t get32(std::string_view b, std::size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<uint8_t>(b[at + i])) << (8 * i);
  return v;
}
}  // namespace

std::string Uplink::bytes() const {
  std::string s(1, kUplinkTag);
  put32(s, seq);
  s.push_back(static_cast<char>(channel));
  s.push_back(static_cast<char>(rate));
  s.append(reinterpret_cast<const char*>(address.data()), address.size());
  return s + packet;
}

std::optional<Uplink> Uplink::parse(std::string_view b) {
  constexpr std::size_t kHead = 1 + 4 + 2 + kAddressSize;
  if (b.size() <= kHead || b.size() > kHead + kMaxPacket || b[0] != kUplinkTag) return std::nullopt;
  const auto rate = static_cast<uint8_t>(b[6]);
  if (rate > static_cast<uint8_t>(DataRate::k2M)) return std::nullopt;
  Uplink u;
  u.seq = get32(b, 1);
  u.channel = static_cast<uint8_t>(b[5]);
  u.rate = static_cast<DataRate>(rate);
  for (std::size_t i = 0; i < kAddressSize; ++i) u.address[i] = static_cast<uint8_t>(b[7 + i]);
  u.packet = std::string(b.substr(kHead));
  return u;
}

std::string Downlink::bytes() const {
  std::string s(1, kDownlinkTag);
  put32(s, seq);
  s.push_back(static_cast<char>((acked ? 1 : 0) | (power_detector ? 2 : 0)));
  return s + (acked ? payload : std::string{});
}

std::optional<Downlink> Downlink::parse(std::string_view b) {
  if (b.size() < 6 || b.size() > 6 + kMaxPacket || b[0] != kDownlinkTag) return std::nullopt;
  Downlink d;
  d.seq = get32(b, 1);
  const auto flags = static_cast<uint8_t>(b[5]);
  d.acked = (flags & 1) != 0;
  d.power_detector = (flags & 2) != 0;
  if (d.acked) d.payload = std::string(b.substr(6));
  return d;
}
}  // namespace air

}  // namespace rig::protocols::crazyradio
