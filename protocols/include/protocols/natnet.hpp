#pragma once
// OptiTrack NatNet over UDP (protocols/docs/natnet-notes.md), sans-I/O: message framing,
// server info, model definitions and frames of data for rigid bodies, in the NatNet 3.1 layout
// that every public client parses identically. Encoders for the simulator, decoders for rigd's
// driver (and the tests' independent checks). Little-endian. Decoders return nullopt on any
// malformed or truncated input, never read past the datagram, never throw.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rig::protocols::natnet {

enum MessageId : uint16_t {
  kConnect = 0,
  kServerInfo = 1,
  kRequest = 2,
  kResponse = 3,
  kRequestModelDef = 4,
  kModelDef = 5,
  kRequestFrameOfData = 6,
  kFrameOfData = 7,
  kMessageString = 8,
  kDisconnect = 9,
  kKeepAlive = 10,
  kEchoRequest = 12,
  kEchoResponse = 13,
  kDiscovery = 14,
  kUnrecognizedRequest = 100,
};

struct Header {
  uint16_t id = 0;
  uint16_t size = 0;  ///< payload bytes after the 4-byte header
};
/// Header and payload of a datagram; nullopt if shorter than its header says.
std::optional<std::pair<Header, std::string_view>> split(std::string_view datagram);
std::string message(uint16_t id, std::string_view payload = {});

struct ServerInfo {
  std::string app_name = "Motive";
  std::array<uint8_t, 4> app_version{3, 1, 0, 0};
  std::array<uint8_t, 4> natnet_version{3, 1, 0, 0};
  uint64_t clock_hz = 1'000'000'000;  ///< high-resolution clock ticks per second
  uint16_t data_port = 1511;
  bool multicast = false;
  std::array<uint8_t, 4> multicast_group{239, 255, 42, 99};
};
std::string encode_server_info(const ServerInfo& s);  ///< a whole datagram (283 bytes)
std::optional<ServerInfo> decode_server_info(std::string_view payload);

struct RigidBodyDescription {
  std::string name;
  int32_t id = 1;
  int32_t parent = -1;
  std::array<float, 3> offset{};
  std::vector<std::array<float, 3>> markers;  ///< positions relative to the pivot
};
/// NAT_MODELDEF datagram for rigid bodies (NatNet 3.1).
std::string encode_model_def(const std::vector<RigidBodyDescription>& bodies);
std::optional<std::vector<RigidBodyDescription>> decode_model_def(std::string_view payload);

struct RigidBody {
  int32_t id = 1;
  std::array<float, 3> pos{};             ///< metres, in Motive's up-axis convention
  std::array<float, 4> quat{0, 0, 0, 1};  ///< qx, qy, qz, qw
  float mean_error = 0;
  bool tracked = true;  ///< params bit 0
};
struct Frame {
  int32_t frame_number = 0;
  std::vector<RigidBody> bodies;
  uint32_t timecode = 0, timecode_sub = 0;
  double timestamp_s = 0;  ///< seconds since the server started
  uint64_t mid_exposure_ticks = 0, data_received_ticks = 0, transmit_ticks = 0;
  int16_t params = 0;  ///< bit 0 recording, bit 1 tracked models changed
};
/// NAT_FRAMEOFDATA datagram (NatNet 3.1: no section sizes, no assets, no precision time).
std::string encode_frame(const Frame& f);
/// Decodes a 3.x frame payload (4.1 when `major`/`minor` say so: section sizes, assets,
/// precision timestamp are skipped).
std::optional<Frame> decode_frame(std::string_view payload, int major = 3, int minor = 1);

/// NAT_ECHORESPONSE: the client's u64 echoed plus the server's receive time in ticks.
std::string encode_echo_response(uint64_t client_stamp, uint64_t server_ticks);

}  // namespace rig::protocols::natnet
