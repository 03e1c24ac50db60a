#include "protocols/natnet.hpp"

#include <cstring>

namespace rig::protocols::natnet {
namespace {

template <class T>
void put(std::string& o, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // x86-64 and ARM hosts are little-endian, as the wire is
  o.append(b, sizeof(T));
}
void put_cstr(std::string& o, std::string_view s) {
  o.append(s);
  o += '\0';
}

// Bounds-checked reader.
class Reader {
 public:
  explicit Reader(std::string_view d) : d_(d) {}
  template <class T>
  bool get(T& v) {
    if (p_ + sizeof(T) > d_.size()) return false;
    std::memcpy(&v, d_.data() + p_, sizeof(T));
    p_ += sizeof(T);
    return true;
  }
  bool cstr(std::string& s) {
    const auto e = d_.find('\0', p_);
    if (e == std::string_view::npos) return false;
    s.assign(d_.substr(p_, e - p_));
    p_ = e + 1;
    return true;
  }
  bool skip(std::size_t n) {
    if (p_ + n > d_.size()) return false;
    p_ += n;
    return true;
  }
  std::size_t pos() const { return p_; }

 private:
  std::string_view d_;
  std::size_t p_ = 0;
};

}  // namespace

std::optional<std::pair<Header, std::string_view>> split(std::string_view d) {
  Reader r(d);
  Header h;
  if (!r.get(h.id) || !r.get(h.size) || d.size() < 4u + h.size) return std::nullopt;
  return std::make_pair(h, d.substr(4, h.size));
}

std::string message(uint16_t id, std::string_view payload) {
  std::string o;
  put<uint16_t>(o, id);
  put<uint16_t>(o, static_cast<uint16_t>(payload.size()));
  o.append(payload);
  return o;
}

std::string encode_server_info(const ServerInfo& s) {
  std::string p(256, '\0');
  std::memcpy(p.data(), s.app_name.data(), std::min<std::size_t>(255, s.app_name.size()));
  for (uint8_t v : s.app_version) p += static_cast<char>(v);
  for (uint8_t v : s.natnet_version) p += static_cast<char>(v);
  put<uint64_t>(p, s.clock_hz);
  put<uint16_t>(p, s.data_port);
  p += static_cast<char>(s.multicast ? 1 : 0);
  for (uint8_t v : s.multicast_group) p += static_cast<char>(v);
  return message(kServerInfo, p);
}

std::optional<ServerInfo> decode_server_info(std::string_view payload) {
  if (payload.size() < 264) return std::nullopt;
  ServerInfo s;
  s.app_name.assign(payload.data(), strnlen(payload.data(), 256));
  for (int i = 0; i < 4; ++i)
    s.app_version[static_cast<std::size_t>(i)] = static_cast<uint8_t>(payload[256 + static_cast<std::size_t>(i)]);
  for (int i = 0; i < 4; ++i)
    s.natnet_version[static_cast<std::size_t>(i)] = static_cast<uint8_t>(payload[260 + static_cast<std::size_t>(i)]);
  if (payload.size() >= 279) {
    Reader r(payload.substr(264));
    uint8_t m = 0;
    r.get(s.clock_hz);
    r.get(s.data_port);
    r.get(m);
    s.multicast = m != 0;
    for (auto& g : s.multicast_group) r.get(g);
  }
  return s;
}

std::string encode_model_def(const std::vector<RigidBodyDescription>& bodies) {
  std::string p;
  put<int32_t>(p, static_cast<int32_t>(bodies.size()));
  for (const auto& b : bodies) {
    put<int32_t>(p, 1);  // dataset type: rigid body
    put_cstr(p, b.name);
    put<int32_t>(p, b.id);
    put<int32_t>(p, b.parent);
    for (float v : b.offset) put<float>(p, v);
    put<int32_t>(p, static_cast<int32_t>(b.markers.size()));
    for (const auto& m : b.markers)
      for (float v : m) put<float>(p, v);
    for (std::size_t i = 0; i < b.markers.size(); ++i) put<int32_t>(p, 0);  // required active labels
  }
  return message(kModelDef, p);
}

std::optional<std::vector<RigidBodyDescription>> decode_model_def(std::string_view payload) {
  Reader r(payload);
  int32_t n = 0;
  if (!r.get(n) || n < 0 || n > 10000) return std::nullopt;
  std::vector<RigidBodyDescription> out;
  for (int32_t i = 0; i < n; ++i) {
    int32_t type = 0;
    if (!r.get(type)) return std::nullopt;
    if (type != 1) return std::nullopt;  // a 3.1 simulator sends rigid bodies only
    RigidBodyDescription b;
    int32_t nm = 0;
    if (!r.cstr(b.name) || !r.get(b.id) || !r.get(b.parent)) return std::nullopt;
    for (auto& v : b.offset)
      if (!r.get(v)) return std::nullopt;
    if (!r.get(nm) || nm < 0 || nm > 10000) return std::nullopt;
    b.markers.resize(static_cast<std::size_t>(nm));
    for (auto& m : b.markers)
      for (auto& v : m)
        if (!r.get(v)) return std::nullopt;
    if (!r.skip(4u * static_cast<std::size_t>(nm))) return std::nullopt;
    out.push_back(std::move(b));
  }
  return out;
}

std::string encode_frame(const Frame& f) {
  std::string p;
  put<int32_t>(p, f.frame_number);
  put<int32_t>(p, 0);  // marker sets
  put<int32_t>(p, 0);  // other (unlabelled) markers
  put<int32_t>(p, static_cast<int32_t>(f.bodies.size()));
  for (const auto& b : f.bodies) {
    put<int32_t>(p, b.id);
    for (float v : b.pos) put<float>(p, v);
    for (float v : b.quat) put<float>(p, v);
    put<float>(p, b.mean_error);
    put<int16_t>(p, static_cast<int16_t>(b.tracked ? 1 : 0));
  }
  put<int32_t>(p, 0);  // skeletons
  put<int32_t>(p, 0);  // labelled markers
  put<int32_t>(p, 0);  // force plates
  put<int32_t>(p, 0);  // devices
  put<uint32_t>(p, f.timecode);
  put<uint32_t>(p, f.timecode_sub);
  put<double>(p, f.timestamp_s);
  put<uint64_t>(p, f.mid_exposure_ticks);
  put<uint64_t>(p, f.data_received_ticks);
  put<uint64_t>(p, f.transmit_ticks);
  put<int16_t>(p, f.params);
  put<int32_t>(p, 0);  // end of data
  return message(kFrameOfData, p);
}

std::optional<Frame> decode_frame(std::string_view payload, int major, int minor) {
  const bool sized = (major == 4 && minor > 0) || major > 4;
  Reader r(payload);
  Frame f;
  int32_t n = 0, sz = 0;
  auto section = [&]() { return !sized || r.get(sz); };
  if (!r.get(f.frame_number)) return std::nullopt;
  // Marker sets: name, count, positions.
  if (!r.get(n) || n < 0 || !section()) return std::nullopt;
  for (int32_t i = 0; i < n; ++i) {
    std::string name;
    int32_t m = 0;
    if (!r.cstr(name) || !r.get(m) || m < 0 || !r.skip(12u * static_cast<std::size_t>(m))) return std::nullopt;
  }
  if (!r.get(n) || n < 0 || !section() || !r.skip(12u * static_cast<std::size_t>(n))) return std::nullopt;
  if (!r.get(n) || n < 0 || n > 100000 || !section()) return std::nullopt;
  for (int32_t i = 0; i < n; ++i) {
    RigidBody b;
    int16_t params = 0;
    if (!r.get(b.id)) return std::nullopt;
    for (auto& v : b.pos)
      if (!r.get(v)) return std::nullopt;
    for (auto& v : b.quat)
      if (!r.get(v)) return std::nullopt;
    if (!r.get(b.mean_error) || !r.get(params)) return std::nullopt;
    b.tracked = (params & 1) != 0;
    f.bodies.push_back(b);
  }
  // Skeletons, assets (4.1+), labelled markers, force plates, devices: skipped.
  if (!r.get(n) || n < 0 || !section()) return std::nullopt;
  for (int32_t i = 0; i < n; ++i) {
    int32_t id = 0, nrb = 0;
    if (!r.get(id) || !r.get(nrb) || nrb < 0 || !r.skip(38u * static_cast<std::size_t>(nrb))) return std::nullopt;
  }
  if (sized) {
    if (!r.get(n) || n < 0 || !section()) return std::nullopt;
    if (!r.skip(static_cast<std::size_t>(sz))) return std::nullopt;
  }
  if (!r.get(n) || n < 0 || !section() || !r.skip(30u * static_cast<std::size_t>(n))) return std::nullopt;
  for (int k = 0; k < 2; ++k) {  // force plates, then devices: id, channels × (frames × f32)
    if (!r.get(n) || n < 0 || !section()) return std::nullopt;
    for (int32_t i = 0; i < n; ++i) {
      int32_t id = 0, ch = 0;
      if (!r.get(id) || !r.get(ch) || ch < 0) return std::nullopt;
      for (int32_t c = 0; c < ch; ++c) {
        int32_t fr = 0;
        if (!r.get(fr) || fr < 0 || !r.skip(4u * static_cast<std::size_t>(fr))) return std::nullopt;
      }
    }
  }
  if (!r.get(f.timecode) || !r.get(f.timecode_sub) || !r.get(f.timestamp_s) || !r.get(f.mid_exposure_ticks) ||
      !r.get(f.data_received_ticks) || !r.get(f.transmit_ticks)) {
    return std::nullopt;
  }
  if (sized && !r.skip(8)) return std::nullopt;
  if (!r.get(f.params)) return std::nullopt;
  return f;
}

std::string encode_echo_response(uint64_t client_stamp, uint64_t server_ticks) {
  std::string p;
  put<uint64_t>(p, client_stamp);
  put<uint64_t>(p, server_ticks);
  return message(kEchoResponse, p);
}

}  // namespace rig::protocols::natnet
