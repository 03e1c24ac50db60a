#pragma once
// Crazyflie CRTP (protocols/docs/crtp-notes.md), sans-I/O: packets, the CPX-over-UART framing
// cflib's serial driver speaks, TOC entries, parameter and log value types, log data packets.
// Shared by rigd's Crazyflie driver and the simulator. Little-endian. Decoders return nullopt
// (or count errors) on malformed input; nothing throws.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rig::protocols::crtp {

inline constexpr std::size_t kMaxPayload = 30;

namespace port {
inline constexpr uint8_t kConsole = 0, kParam = 2, kCommander = 3, kMem = 4, kLog = 5, kLocalization = 6,
                         kSupervisor = 9, kPlatform = 13, kLink = 15;
}
namespace errno_ {
inline constexpr uint8_t kOk = 0, kNoEnt = 2, kTooBig = 7, kNoExec = 8, kNoMem = 12, kAccess = 13, kExist = 17,
                         kInval = 22;
}

struct Packet {
  uint8_t port = 0, channel = 0;
  std::string data;  ///< 0–30 payload bytes
  /// Header bits 2–3: cflib sets both; the firmware's CRTP_HEADER leaves them 0, but a reply
  /// that reuses the received packet keeps them. Receivers ignore them.
  bool link_bits = false;
  uint8_t header() const {
    return static_cast<uint8_t>((port & 0x0F) << 4 | (link_bits ? 0x0C : 0) | (channel & 0x03));
  }
  bool is_null() const { return port == port::kLink && channel == 3; }
  std::string bytes() const { return std::string(1, static_cast<char>(header())) + data; }
  friend bool operator==(const Packet&, const Packet&) = default;
};
/// One CRTP packet from a datagram (UDP: one packet per datagram); nullopt if empty or > 31 bytes.
std::optional<Packet> parse(std::string_view bytes);

// --- value types --------------------------------------------------------------------------
/// Parameter type byte: bits 0–1 size (1/2/4/8 B), 0x04 float, 0x08 unsigned, 0x20 core,
/// 0x40 read-only.
namespace ptype {
inline constexpr uint8_t kInt8 = 0x00, kInt16 = 0x01, kInt32 = 0x02, kFloat = 0x06, kUint8 = 0x08, kUint16 = 0x09,
                         kUint32 = 0x0A, kCore = 0x20, kReadOnly = 0x40;
}
/// Log type codes (log.h): 1 u8, 2 u16, 3 u32, 4 i8, 5 i16, 6 i32, 7 float, 8 fp16.
namespace ltype {
inline constexpr uint8_t kUint8 = 1, kUint16 = 2, kUint32 = 3, kInt8 = 4, kInt16 = 5, kInt32 = 6, kFloat = 7, kFp16 = 8;
}
int param_size(uint8_t type);  ///< bytes of a parameter value
int log_size(uint8_t type);    ///< bytes of a log value; 0 for an unknown code
/// Packs `v` as the given log type (integers truncated as the firmware's casts do).
void pack_log_value(std::string& out, uint8_t type, double v);
std::optional<double> unpack_log_value(std::string_view bytes, uint8_t type);
void pack_param_value(std::string& out, uint8_t type, double v);
std::optional<double> unpack_param_value(std::string_view bytes, uint8_t type);

/// A TOC item V2 reply payload after the command byte: id u16, type, group\0, name\0.
struct TocItem {
  uint16_t id = 0;
  uint8_t type = 0;
  std::string group, name;
};
std::string encode_toc_item(const TocItem& t);                  ///< including the leading command byte 0x02
std::optional<TocItem> decode_toc_item(std::string_view data);  ///< `data` starts with 0x02

/// Log data packet payload: block id, 24-bit ms timestamp, values.
struct LogData {
  uint8_t block = 0;
  uint32_t timestamp_ms = 0;  ///< 24 bits, wraps
  std::string values;
};
std::optional<LogData> decode_log_data(std::string_view data);
std::string encode_log_data(const LogData& d);

// --- CPX over UART (cflib serial://, 576000 baud) ------------------------------------------
// Frame: 0xFF | len | wire[len] | xor(0xFF .. last wire byte). len 0 is the clear-to-send token.
// wire = CPX header (2 bytes: last<<6|src<<3|dst, version<<6|function) + data.
namespace cpx {
inline constexpr uint8_t kStm32 = 1, kEsp32 = 2, kHost = 3, kGap8 = 4;
inline constexpr uint8_t kSystem = 1, kConsole = 2, kCrtp = 3;
inline constexpr std::size_t kMaxWire = 100;

struct Message {
  uint8_t source = 0, destination = 0, function = 0;
  bool last = true;
  std::string data;
};
std::string encode(const Message& m);
std::string cts();  ///< 0xFF 0x00

/// Incremental receiver: frames and CTS tokens; bad checksums and lengths are counted and skipped.
class Decoder {
 public:
  struct Item {
    bool cts = false;
    Message message;  ///< when !cts
  };
  void feed(std::string_view bytes);
  std::optional<Item> poll();
  uint64_t checksum_errors() const { return checksum_errors_; }
  uint64_t resyncs() const { return resyncs_; }

 private:
  std::string buf_;
  std::vector<Item> out_;
  std::size_t next_ = 0;
  uint64_t checksum_errors_ = 0, resyncs_ = 0;
};
}  // namespace cpx

}  // namespace rig::protocols::crtp
