#pragma once
// OptiTrack NatNet over UDP (protocols/docs/natnet-notes.md), sans-I/O: message framing, server
// info, model definitions (rigid bodies, marker sets) and frames of data (marker sets, rigid
// bodies, labelled markers). Encoders for the simulator, decoders for rigd's driver and the tests.
// Little-endian. Every encoder and decoder takes the stream version the server announced in its
// server info: 3.x (3.0 and 3.1 are identical) and 4.1 are the layouts pinned by tests (3.0 by a
// real Motive 2.1 capture, 4.1 by the SDK 4.x samples' parsers); the version gates are the SDK
// samples' (4.0+: marker names in rigid-body descriptions; 4.1+: per-section byte counts, assets,
// precision timestamp; 4.2+: a rigid-body description orientation). Decoders return nullopt on
// any malformed or truncated input, never read past the datagram, never throw.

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
  kDisconnectByTimeout = 11,
  kEchoRequest = 12,
  kEchoResponse = 13,
  kDiscovery = 14,
  kUnrecognizedRequest = 100,
};

/// major, minor, build, revision.
using Version = std::array<uint8_t, 4>;
/// What Motive 3.1 announces and streams (natnet-notes.md §5): application 3.1, NatNet 4.1.
inline constexpr Version kMotiveVersion{3, 1, 0, 0};
inline constexpr Version kStreamVersion{4, 1, 0, 0};

struct Header {
  uint16_t id = 0;
  uint16_t size = 0;  ///< payload bytes after the 4-byte header
};
/// Header and payload of a datagram; nullopt if shorter than its header says.
std::optional<std::pair<Header, std::string_view>> split(std::string_view datagram);
std::string message(uint16_t id, std::string_view payload = {});

struct ServerInfo {
  std::string app_name = "Motive";
  Version app_version = kMotiveVersion;
  Version natnet_version = kStreamVersion;
  uint64_t clock_hz = 1'000'000'000;  ///< high-resolution clock ticks per second
  uint16_t data_port = 1511;          ///< advertised DataPort (not necessarily a port the server binds)
  bool multicast = false;
  std::array<uint8_t, 4> multicast_group{239, 255, 42, 99};
};
std::string encode_server_info(const ServerInfo& s);  ///< a whole datagram (283 bytes, as Motive's)
/// Reads the name up to its NUL (Motive leaves garbage after it); the connection fields only
/// when the payload has all 279 bytes.
std::optional<ServerInfo> decode_server_info(std::string_view payload);

struct RigidBodyDescription {
  std::string name;
  int32_t id = 1;
  int32_t parent = -1;
  std::array<float, 3> offset{};              ///< from the parent; (0,0,0) for a top-level body
  std::vector<std::array<float, 3>> markers;  ///< positions relative to the pivot, body frame, metres
  std::vector<std::string> marker_names;      ///< 4.0+ only; missing entries are sent empty
};
struct MarkerSetDescription {
  std::string name;
  std::vector<std::string> markers;
};
struct ModelDef {
  std::vector<RigidBodyDescription> rigid_bodies;
  std::vector<MarkerSetDescription> marker_sets;
};
/// NAT_MODELDEF datagram: the rigid bodies, then the marker sets (Motive's order). Required
/// active labels are sent as 0 (passive markers).
std::string encode_model_def(const ModelDef& m, const Version& v = kStreamVersion);
/// Rigid bodies and marker sets; other dataset types are skipped in 4.1+ (they carry a size) and
/// rejected in 3.x (they cannot be skipped).
std::optional<ModelDef> decode_model_def(std::string_view payload, const Version& v);

/// Labelled-marker params bits (NatNetTypes.h 4.1).
enum MarkerParams : int16_t {
  kMarkerOccluded = 0x01,
  kMarkerPointCloudSolved = 0x02,
  kMarkerModelFilled = 0x04,
  kMarkerHasModel = 0x08,
  kMarkerUnlabeled = 0x10,
  kMarkerActive = 0x20,
};
/// A labelled marker's id: the asset's (rigid body's) streaming id in the high 16 bits, the
/// marker's 1-based index in the asset's description in the low 16 bits.
constexpr int32_t marker_id(int32_t model, int32_t index) {
  return static_cast<int32_t>((static_cast<uint32_t>(model) << 16) | (static_cast<uint32_t>(index) & 0xffffu));
}

struct MarkerSet {
  std::string name;
  std::vector<std::array<float, 3>> markers;  ///< global positions, metres
};
struct RigidBody {
  int32_t id = 1;
  std::array<float, 3> pos{};             ///< metres, in Motive's up-axis convention
  std::array<float, 4> quat{0, 0, 0, 1};  ///< qx, qy, qz, qw
  float mean_error = 0;
  bool tracked = true;  ///< params bit 0
};
struct LabeledMarker {  ///< 26 bytes on the wire
  int32_t id = 0;       ///< marker_id()
  std::array<float, 3> pos{};
  float size = 0;  ///< diameter, metres
  int16_t params = 0;
  float residual = 0;  ///< metres
};
struct Frame {
  int32_t frame_number = 0;
  std::vector<MarkerSet> marker_sets;
  std::vector<std::array<float, 3>> other_markers;  ///< the deprecated "other markers" list
  std::vector<RigidBody> bodies;
  std::vector<LabeledMarker> labeled_markers;
  uint32_t timecode = 0, timecode_sub = 0;
  double timestamp_s = 0;  ///< seconds since the server started
  uint64_t mid_exposure_ticks = 0, data_received_ticks = 0, transmit_ticks = 0;
  uint32_t precision_s = 0, precision_frac_s = 0;  ///< 4.1+: external (PTP) time, 0 if none
  int16_t params = 0;                              ///< bit 0 recording, bit 1 tracked models changed
};
/// NAT_FRAMEOFDATA datagram. Skeletons, assets, force plates and devices are sent empty.
std::string encode_frame(const Frame& f, const Version& v = kStreamVersion);
/// Skeletons, assets, force plates and devices are skipped.
std::optional<Frame> decode_frame(std::string_view payload, const Version& v);

/// NAT_ECHORESPONSE: the client's u64 echoed plus the server's receive time in ticks.
std::string encode_echo_response(uint64_t client_stamp, uint64_t server_ticks);

}  // namespace rig::protocols::natnet
