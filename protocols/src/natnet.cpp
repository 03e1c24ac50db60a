#include "protocols/natnet.hpp"

#include <cstring>

namespace rig::protocols::natnet {
namespace {

// Version gates, as the SDK 4.x samples (PacketClient, PythonClient) apply them.
bool section_sizes(const Version& v) {  // frame section byte counts, assets, precision time, dataset sizes
  return (v[0] == 4 && v[1] > 0) || v[0] > 4;
}
bool rb_marker_names(const Version& v) {
  return v[0] >= 4;
}
bool rb_description_orientation(const Version& v) {
  return (v[0] == 4 && v[1] >= 2) || v[0] > 4;
}

constexpr int32_t kDatasetMarkerSet = 0, kDatasetRigidBody = 1;
constexpr std::size_t kServerInfoBytes = 279;  // sSender_Server, packed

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
void put_xyz(std::string& o, const std::array<float, 3>& p) {
  for (float v : p) put<float>(o, v);
}

// A byte count (4.1+) for what follows it up to close(): frame sections and model datasets.
class Sized {
 public:
  Sized(std::string& o, bool on) : o_(&o), at_(o.size()), on_(on) {
    if (on_) put<int32_t>(o, 0);
  }
  void close() {
    if (!on_) return;
    const auto n = static_cast<int32_t>(o_->size() - at_ - 4);
    std::memcpy(o_->data() + at_, &n, 4);
  }

 private:
  std::string* o_;
  std::size_t at_;
  bool on_;
};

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
  bool xyz(std::array<float, 3>& p) { return get(p[0]) && get(p[1]) && get(p[2]); }
  bool cstr(std::string& s) {
    const auto e = d_.find('\0', p_);
    if (e == std::string_view::npos) return false;
    s.assign(d_.substr(p_, e - p_));
    p_ = e + 1;
    return true;
  }
  bool skip(std::size_t n) {
    if (n > d_.size() - p_) return false;
    p_ += n;
    return true;
  }
  /// A count, then (when `sized`) the byte count of what follows; end() checks and skips to it.
  bool open(int32_t& n, bool sized, int32_t max = 1'000'000) {
    if (!get(n) || n < 0 || n > max) return false;
    return open_size(sized);
  }
  bool open_size(bool sized) {
    sized_ = sized;
    if (!sized) return true;
    int32_t sz = 0;
    if (!get(sz) || sz < 0 || static_cast<std::size_t>(sz) > d_.size() - p_) return false;
    end_ = p_ + static_cast<std::size_t>(sz);
    return true;
  }
  /// Section end: what was read must fit the byte count; anything unread inside it is skipped.
  bool end() {
    if (!sized_) return true;
    if (p_ > end_) return false;
    p_ = end_;
    return true;
  }

 private:
  std::string_view d_;
  std::size_t p_ = 0, end_ = 0;
  bool sized_ = false;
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
  for (std::size_t i = 0; i < 4; ++i) s.app_version[i] = static_cast<uint8_t>(payload[256 + i]);
  for (std::size_t i = 0; i < 4; ++i) s.natnet_version[i] = static_cast<uint8_t>(payload[260 + i]);
  if (payload.size() >= kServerInfoBytes) {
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

std::string encode_model_def(const ModelDef& m, const Version& v) {
  const bool sized = section_sizes(v);
  std::string p;
  put<int32_t>(p, static_cast<int32_t>(m.rigid_bodies.size() + m.marker_sets.size()));
  for (const auto& b : m.rigid_bodies) {
    put<int32_t>(p, kDatasetRigidBody);
    Sized size(p, sized);
    put_cstr(p, b.name);
    put<int32_t>(p, b.id);
    put<int32_t>(p, b.parent);
    put_xyz(p, b.offset);
    if (rb_description_orientation(v)) {
      for (float q : {0.0f, 0.0f, 0.0f, 1.0f}) put<float>(p, q);
    }
    put<int32_t>(p, static_cast<int32_t>(b.markers.size()));
    for (const auto& mk : b.markers) put_xyz(p, mk);
    for (std::size_t i = 0; i < b.markers.size(); ++i) put<int32_t>(p, 0);  // required active labels
    if (rb_marker_names(v)) {
      for (std::size_t i = 0; i < b.markers.size(); ++i)
        put_cstr(p, i < b.marker_names.size() ? b.marker_names[i] : std::string());
    }
    size.close();
  }
  for (const auto& s : m.marker_sets) {
    put<int32_t>(p, kDatasetMarkerSet);
    Sized size(p, sized);
    put_cstr(p, s.name);
    put<int32_t>(p, static_cast<int32_t>(s.markers.size()));
    for (const auto& n : s.markers) put_cstr(p, n);
    size.close();
  }
  return message(kModelDef, p);
}

std::optional<ModelDef> decode_model_def(std::string_view payload, const Version& v) {
  const bool sized = section_sizes(v);
  Reader r(payload);
  int32_t n = 0;
  if (!r.get(n) || n < 0 || n > 10000) return std::nullopt;
  ModelDef out;
  for (int32_t i = 0; i < n; ++i) {
    int32_t type = 0, nm = 0;
    if (!r.get(type) || !r.open_size(sized)) return std::nullopt;
    if (type == kDatasetRigidBody) {
      RigidBodyDescription b;
      if (!r.cstr(b.name) || !r.get(b.id) || !r.get(b.parent) || !r.xyz(b.offset)) return std::nullopt;
      if (rb_description_orientation(v) && !r.skip(16)) return std::nullopt;
      if (!r.get(nm) || nm < 0 || nm > 10000) return std::nullopt;
      b.markers.resize(static_cast<std::size_t>(nm));
      for (auto& mk : b.markers)
        if (!r.xyz(mk)) return std::nullopt;
      if (!r.skip(4u * static_cast<std::size_t>(nm))) return std::nullopt;  // required active labels
      if (rb_marker_names(v)) {
        b.marker_names.resize(static_cast<std::size_t>(nm));
        for (auto& s : b.marker_names)
          if (!r.cstr(s)) return std::nullopt;
      }
      out.rigid_bodies.push_back(std::move(b));
    } else if (type == kDatasetMarkerSet) {
      MarkerSetDescription s;
      if (!r.cstr(s.name) || !r.get(nm) || nm < 0 || nm > 10000) return std::nullopt;
      s.markers.resize(static_cast<std::size_t>(nm));
      for (auto& name : s.markers)
        if (!r.cstr(name)) return std::nullopt;
      out.marker_sets.push_back(std::move(s));
    } else if (!sized) {
      return std::nullopt;  // 3.x: no size to skip an unknown dataset by
    }
    if (!r.end()) return std::nullopt;
  }
  return out;
}

std::string encode_frame(const Frame& f, const Version& v) {
  const bool sized = section_sizes(v);
  std::string p;
  auto section = [&](std::size_t count) {
    put<int32_t>(p, static_cast<int32_t>(count));
    return Sized(p, sized);
  };
  put<int32_t>(p, f.frame_number);
  auto s = section(f.marker_sets.size());
  for (const auto& m : f.marker_sets) {
    put_cstr(p, m.name);
    put<int32_t>(p, static_cast<int32_t>(m.markers.size()));
    for (const auto& mk : m.markers) put_xyz(p, mk);
  }
  s.close();
  s = section(f.other_markers.size());
  for (const auto& mk : f.other_markers) put_xyz(p, mk);
  s.close();
  s = section(f.bodies.size());
  for (const auto& b : f.bodies) {
    put<int32_t>(p, b.id);
    put_xyz(p, b.pos);
    for (float q : b.quat) put<float>(p, q);
    put<float>(p, b.mean_error);
    put<int16_t>(p, static_cast<int16_t>(b.tracked ? 1 : 0));
  }
  s.close();
  section(0).close();             // skeletons
  if (sized) section(0).close();  // assets
  s = section(f.labeled_markers.size());
  for (const auto& m : f.labeled_markers) {
    put<int32_t>(p, m.id);
    put_xyz(p, m.pos);
    put<float>(p, m.size);
    put<int16_t>(p, m.params);
    put<float>(p, m.residual);
  }
  s.close();
  section(0).close();  // force plates
  section(0).close();  // devices
  put<uint32_t>(p, f.timecode);
  put<uint32_t>(p, f.timecode_sub);
  put<double>(p, f.timestamp_s);
  put<uint64_t>(p, f.mid_exposure_ticks);
  put<uint64_t>(p, f.data_received_ticks);
  put<uint64_t>(p, f.transmit_ticks);
  if (sized) {
    put<uint32_t>(p, f.precision_s);
    put<uint32_t>(p, f.precision_frac_s);
  }
  put<int16_t>(p, f.params);
  put<int32_t>(p, 0);  // end of data
  return message(kFrameOfData, p);
}

std::optional<Frame> decode_frame(std::string_view payload, const Version& v) {
  const bool sized = section_sizes(v);
  Reader r(payload);
  Frame f;
  int32_t n = 0;
  if (!r.get(f.frame_number)) return std::nullopt;
  if (!r.open(n, sized, 10000)) return std::nullopt;
  f.marker_sets.resize(static_cast<std::size_t>(n));
  for (auto& m : f.marker_sets) {
    int32_t k = 0;
    if (!r.cstr(m.name) || !r.get(k) || k < 0 || k > 100000) return std::nullopt;
    m.markers.resize(static_cast<std::size_t>(k));
    for (auto& mk : m.markers)
      if (!r.xyz(mk)) return std::nullopt;
  }
  if (!r.end() || !r.open(n, sized)) return std::nullopt;
  f.other_markers.resize(static_cast<std::size_t>(n));
  for (auto& mk : f.other_markers)
    if (!r.xyz(mk)) return std::nullopt;
  if (!r.end() || !r.open(n, sized, 100000)) return std::nullopt;
  for (int32_t i = 0; i < n; ++i) {
    RigidBody b;
    int16_t params = 0;
    if (!r.get(b.id) || !r.xyz(b.pos)) return std::nullopt;
    for (auto& q : b.quat)
      if (!r.get(q)) return std::nullopt;
    if (!r.get(b.mean_error) || !r.get(params)) return std::nullopt;
    b.tracked = (params & 1) != 0;
    f.bodies.push_back(b);
  }
  if (!r.end() || !r.open(n, sized)) return std::nullopt;  // skeletons: id, bones × 38 B
  for (int32_t i = 0; i < n; ++i) {
    int32_t id = 0, nrb = 0;
    if (!r.get(id) || !r.get(nrb) || nrb < 0 || !r.skip(38u * static_cast<std::size_t>(nrb))) return std::nullopt;
  }
  if (!r.end()) return std::nullopt;
  if (sized && (!r.open(n, sized) || !r.end())) return std::nullopt;  // assets: skipped by their byte count
  if (!r.open(n, sized, 1'000'000)) return std::nullopt;
  f.labeled_markers.resize(static_cast<std::size_t>(n));
  for (auto& m : f.labeled_markers) {
    if (!r.get(m.id) || !r.xyz(m.pos) || !r.get(m.size) || !r.get(m.params) || !r.get(m.residual)) return std::nullopt;
  }
  if (!r.end()) return std::nullopt;
  for (int k = 0; k < 2; ++k) {  // force plates, then devices: id, channels × (frames × f32)
    if (!r.open(n, sized)) return std::nullopt;
    for (int32_t i = 0; i < n; ++i) {
      int32_t id = 0, ch = 0;
      if (!r.get(id) || !r.get(ch) || ch < 0) return std::nullopt;
      for (int32_t c = 0; c < ch; ++c) {
        int32_t fr = 0;
        if (!r.get(fr) || fr < 0 || !r.skip(4u * static_cast<std::size_t>(fr))) return std::nullopt;
      }
    }
    if (!r.end()) return std::nullopt;
  }
  if (!r.get(f.timecode) || !r.get(f.timecode_sub) || !r.get(f.timestamp_s) || !r.get(f.mid_exposure_ticks) ||
      !r.get(f.data_received_ticks) || !r.get(f.transmit_ticks)) {
    return std::nullopt;
  }
  if (sized && (!r.get(f.precision_s) || !r.get(f.precision_frac_s))) return std::nullopt;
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
