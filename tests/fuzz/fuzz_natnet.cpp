// NatNet as rigd's mocap client reads it: a datagram's header, then server info, model
// definitions and frames of data in the protocol version the first input byte picks (3.0 to
// 4.1, as Motive streams them). A decoded value re-encodes to a datagram that decodes to a value
// that encodes the same (the encoder writes what the decoder skips as empty).
#include <array>
#include <string>

#include "fuzz_support.hpp"
#include "protocols/natnet.hpp"

namespace n = rig::protocols::natnet;

namespace {

constexpr std::array<n::Version, 4> kVersions{{{3, 0, 0, 0}, {3, 1, 0, 0}, {4, 0, 0, 0}, {4, 1, 0, 0}}};

std::string_view payload_of(const std::string& datagram) {
  const auto s = n::split(datagram);
  FUZZ_CHECK(s.has_value());
  FUZZ_CHECK(s->first.size == s->second.size());
  return s->second;
}

template <class Decode, class Encode>
void round_trip(std::string_view payload, Decode decode, Encode encode) {
  const auto v = decode(payload);
  if (!v) return;
  const std::string once = encode(*v);
  const auto again = decode(payload_of(once));
  FUZZ_CHECK(again.has_value());
  FUZZ_CHECK(encode(*again) == once);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const n::Version& v = kVersions[data[0] % kVersions.size()];
  const std::string_view datagram = rig::fuzz::as_view(data + 1, size - 1);
  const auto split = n::split(datagram);
  if (split) FUZZ_CHECK(split->second.size() == split->first.size && split->second.size() + 4 <= datagram.size());
  // Every decoder on the payload whatever the header's id says: a mislabelled datagram must not
  // crash a decoder either.
  const std::string_view payload = split ? split->second : datagram;
  round_trip(payload, n::decode_server_info, n::encode_server_info);
  round_trip(
      payload, [&](std::string_view p) { return n::decode_model_def(p, v); },
      [&](const n::ModelDef& m) { return n::encode_model_def(m, v); });
  round_trip(
      payload, [&](std::string_view p) { return n::decode_frame(p, v); },
      [&](const n::Frame& f) { return n::encode_frame(f, v); });
  return 0;
}
