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
                         kGenericSetpoint = 7, kSupervisor = 9, kPlatform = 13, kLink = 15;
}
/// Channels and command bytes per port, as the firmware names them (protocols/docs/crtp-notes.md).
/// Replies on the supervisor port carry the command with kReplyBit set.
namespace link {
inline constexpr uint8_t kEcho = 0, kSource = 1, kSink = 2, kNull = 3;
inline constexpr uint8_t kSourceRequest = 0;  ///< payload of the request on kSource
/// The first 18 bytes of the source reply: cflib's check that the peer is a Crazyflie.
inline constexpr std::string_view kSourceMagic = "Bitcraze Crazyflie";
inline constexpr std::size_t kSourceReplySize = 30;  ///< the magic padded with NULs
}  // namespace link
namespace platform {
inline constexpr uint8_t kCommandChannel = 0, kVersionChannel = 1;
inline constexpr uint8_t kArmSystem = 1;           ///< on kCommandChannel (deprecated arming path)
inline constexpr uint8_t kGetProtocolVersion = 0;  ///< on kVersionChannel; reply: cmd, int32 version
/// The oldest protocol version with the V2 TOC commands the drivers use.
inline constexpr uint8_t kMinProtocolVersion = 4;
}  // namespace platform
namespace mem {
inline constexpr uint8_t kInfoChannel = 0, kReadChannel = 1, kWriteChannel = 2;
inline constexpr uint8_t kGetNumber = 1;       ///< on kInfoChannel; reply: cmd, number of memories
inline constexpr uint8_t kGetInfo = 2;         ///< on kInfoChannel, + id; reply: cmd, id, type, u32 size, 8-byte serial
inline constexpr std::size_t kSerialSize = 8;  ///< memories without a serial send 8 zero bytes
inline constexpr uint8_t kReadError = 5;       ///< EIO: the read/write reply's status byte
/// Memory types (mem.h MemoryType_t).
inline constexpr uint8_t kTypeEeprom = 0x00, kTypeOneWire = 0x01, kTypeTrajectory = 0x12, kTypeTester = 0x15,
                         kTypeDeckMemory = 0x19, kTypeDeckCtrlDfu = 0x20;
}  // namespace mem
/// TOC commands, the same on the param and log ports' channel 0.
namespace toc {
inline constexpr uint8_t kChannel = 0;
inline constexpr uint8_t kGetItemV2 = 2, kGetInfoV2 = 3;
}  // namespace toc
namespace param {
inline constexpr uint8_t kTocChannel = toc::kChannel, kReadChannel = 1, kWriteChannel = 2, kMiscChannel = 3;
// On kMiscChannel. Every reply reuses the request (cmd, u16 id, status, …).
inline constexpr uint8_t kSetByName = 0, kValueUpdated = 1, kGetExtendedType = 2, kGetDefaultValue = 6,
                         kGetExtendedTypeV2 = 7, kGetDefaultValueV2 = 8;
inline constexpr uint8_t kExtendedPersistent = 1;  ///< the extended type of a persistent parameter
}  // namespace param
namespace logging {
inline constexpr uint8_t kTocChannel = toc::kChannel, kControlChannel = 1, kDataChannel = 2;
// Control commands; every reply is cmd, block id, errno.
inline constexpr uint8_t kDeleteBlock = 0x02, kStartBlock = 0x03, kStopBlock = 0x04, kReset = 0x05,
                         kCreateBlockV2 = 0x06, kAppendBlockV2 = 0x07, kStartBlockV2 = 0x08;
inline constexpr int kMaxBlockBytes = 26;  ///< LOG_MAX_LEN: value bytes in one data packet
inline constexpr uint8_t kMaxBlocks = 16, kMaxOps = 128;
inline constexpr int kPeriodUnitMs = 10;  ///< kStartBlock's period byte counts these
inline constexpr uint16_t kRawMemoryVar = 0xFFFF;
}  // namespace logging
namespace commander {
inline constexpr uint8_t kRpytChannel = 0;
inline constexpr std::size_t kRpytSize = 14;  ///< roll, pitch, yaw float32, thrust u16
inline constexpr double kMaxThrust = 60000;   ///< the firmware clamps above this
inline constexpr double kMinThrust = 1000;    ///< and sends 0 below this
/// commander.h: a setpoint of lower priority than the active one is dropped.
inline constexpr int kPriorityDisable = 0, kPriorityHighLevel = 1, kPriorityCrtp = 2, kPriorityExtRx = 3;
/// The supervisor's setpoint watchdog (supervisor.c): level out, then free fall and Locked.
inline constexpr int kWatchdogStabilizeMs = 500, kWatchdogShutdownMs = 2000;
}  // namespace commander
/// The generic setpoint port (crtp_commander_generic.c): channel 0 carries a type byte and its
/// packed struct, channel 1 meta commands. No replies.
namespace generic {
inline constexpr uint8_t kSetpointChannel = 0, kMetaChannel = 1;
inline constexpr uint8_t kStop = 0, kLegacyVelocityWorld = 1, kLegacyZDistance = 2, kCppmEmu = 3, kAltHold = 4,
                         kLegacyHover = 5, kFullState = 6, kPosition = 7, kVelocityWorld = 8, kZDistance = 9,
                         kHover = 10, kManual = 11, kTypeCount = 12;
inline constexpr uint8_t kNotifySetpointsStop = 0;  ///< meta command, + u32 remainValidMillisecs (ignored)
}  // namespace generic
namespace localization {
inline constexpr uint8_t kGenericChannel = 1;
inline constexpr uint8_t kEmergencyStop = 3, kEmergencyStopWatchdog = 4;  ///< no replies
}  // namespace localization
namespace supervisor {
inline constexpr uint8_t kInfoChannel = 0, kCommandChannel = 1;
inline constexpr uint8_t kGetStateBitfield = 0x0C;  ///< on kInfoChannel; 0x01..0x0B read single bits
inline constexpr uint8_t kArmSystem = 0x01, kRecoverSystem = 0x02, kEmergencyStop = 0x03,
                         kEmergencyStopWatchdog = 0x04;  ///< on kCommandChannel
inline constexpr uint8_t kReplyBit = 0x80;
/// State bitfield (supervisor.c updateLogData).
inline constexpr uint16_t kCanBeArmed = 1 << 0, kIsArmed = 1 << 1, kAutoArm = 1 << 2, kCanFly = 1 << 3,
                          kIsFlying = 1 << 4, kTumbled = 1 << 5, kLocked = 1 << 6, kCrashed = 1 << 7,
                          kTrajectoryFinished = 1 << 9;  ///< set while no trajectory is loaded
}  // namespace supervisor
/// After the first watchdog packet (supervisor or localization), the drone locks if the next one
/// is later than this.
inline constexpr int kEmergencyStopWatchdogMs = 1000;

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
  bool is_null() const { return port == port::kLink && channel == link::kNull; }
  std::string bytes() const { return std::string(1, static_cast<char>(header())) + data; }
  friend bool operator==(const Packet&, const Packet&) = default;
};
/// One CRTP packet from a datagram (UDP: one packet per datagram); nullopt if empty or > 31 bytes.
std::optional<Packet> parse(std::string_view bytes);

// --- setpoints (port 3 RPYT, port 7 generic) ----------------------------------------------
/// A decoded setpoint as the firmware's setpoint_t holds it (SI units, degrees for angles).
struct Setpoint {
  enum class Mode : uint8_t { kDisable = 0, kAbs = 1, kVelocity = 2 };
  Mode x = Mode::kDisable, y = Mode::kDisable, z = Mode::kDisable;
  Mode roll = Mode::kDisable, pitch = Mode::kDisable, yaw = Mode::kDisable;
  double position[3]{}, velocity[3]{};  ///< m, m/s
  double attitude[3]{};                 ///< roll, pitch, yaw [deg]
  double attitude_rate[3]{};            ///< [deg/s]
  double thrust = 0;                    ///< raw 0..60000 where the packet carries it
  bool velocity_body = false;
  bool stop() const;  ///< every mode Disable and thrust 0: the null setpoint (motors off)
};
/// Decodes channel 0 of the generic port (type byte first). nullopt: the payload size does not
/// match the type (the firmware's ASSERT: it reboots). A type >= kTypeCount decodes as a stop,
/// as the firmware submits its zeroed setpoint.
std::optional<Setpoint> decode_generic_setpoint(std::string_view data);
/// cflib's packets (commander.py, protocol >= 9), the payload after the header.
std::string encode_stop_setpoint();
std::string encode_notify_setpoint_stop(uint32_t remain_valid_ms = 0);  ///< for kMetaChannel
std::string encode_velocity_world_setpoint(float vx, float vy, float vz, float yawrate_deg_s);
std::string encode_hover_setpoint(float vx, float vy, float yawrate_deg_s, float z_m);
std::string encode_position_setpoint(float x, float y, float z, float yaw_deg);

// --- value types --------------------------------------------------------------------------
/// Parameter type byte: bits 0–1 size (1/2/4/8 B), 0x04 float, 0x08 unsigned, 0x10 extended
/// (an extended type to ask for: persistent), 0x20 core, 0x40 read-only.
namespace ptype {
inline constexpr uint8_t kInt8 = 0x00, kInt16 = 0x01, kInt32 = 0x02, kFloat = 0x06, kUint8 = 0x08, kUint16 = 0x09,
                         kUint32 = 0x0A, kExtended = 0x10, kCore = 0x20, kReadOnly = 0x40;
inline constexpr uint8_t kFlags = kExtended | kCore | kReadOnly;  ///< the bits that are not the value type
}  // namespace ptype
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
