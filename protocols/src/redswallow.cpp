#include "protocols/redswallow.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace rig::protocols {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool starts_with(std::string_view s, std::string_view p) {
  return s.substr(0, p.size()) == p;
}

template <class T>
bool parse_num(std::string_view s, T& out) {
  s = trim(s);
  if (s.empty()) return false;
  if constexpr (std::is_floating_point_v<T>) {
    if (s == "inf") {
      out = INFINITY;
      return true;
    }
  }
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

// Value after "key:" with an optional unit suffix, e.g. "175000 Hz".
std::string_view after_colon(std::string_view body, std::string_view unit = {}) {
  auto pos = body.find(':');
  std::string_view v = trim(body.substr(pos + 1));
  if (!unit.empty() && v.size() >= unit.size() && v.substr(v.size() - unit.size()) == unit) {
    v = trim(v.substr(0, v.size() - unit.size()));
  }
  return v;
}

void append_fixed(std::string& out, double v, int decimals) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  out.append(buf, ec == std::errc() ? p : buf);
}

template <class T>
void append_int(std::string& out, T v) {
  char buf[24];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, p);
}

const char* eol(RsDialect d) {
  return d == RsDialect::kTdk ? "\r\n" : "\n";
}

}  // namespace

const RsSensorInfo* RsHeader::sensor(int id) const {
  for (const auto& s : sensors)
    if (s.id == id) return &s;
  return nullptr;
}

void RedSwallowParser::feed(std::string_view bytes) {
  while (!bytes.empty()) {
    auto nl = bytes.find('\n');
    std::string_view piece = bytes.substr(0, nl);
    if (discarding_) {
      if (nl == std::string_view::npos) return;
      discarding_ = false;
      bytes.remove_prefix(nl + 1);
      continue;
    }
    if (partial_.size() + piece.size() > kMaxLine) {
      ++stats_.lines;
      ++stats_.overlong_lines;
      error("line longer than " + std::to_string(kMaxLine) + " bytes: dropped");
      partial_.clear();
      discarding_ = nl == std::string_view::npos;
      if (nl == std::string_view::npos) return;
      bytes.remove_prefix(nl + 1);
      continue;
    }
    if (nl == std::string_view::npos) {
      partial_.append(piece);
      return;
    }
    if (partial_.empty()) {
      parse_line(piece);
    } else {
      partial_.append(piece);
      parse_line(partial_);
      partial_.clear();
    }
    bytes.remove_prefix(nl + 1);
  }
}

void RedSwallowParser::finish() {
  if (!partial_.empty() && !discarding_) parse_line(partial_);
  partial_.clear();
  discarding_ = false;
}

std::optional<RsEvent> RedSwallowParser::poll() {
  if (events_.empty()) return std::nullopt;
  RsEvent e = std::move(events_.front());
  events_.pop_front();
  return e;
}

void RedSwallowParser::error(std::string reason) {
  ++stats_.errors;
  events_.push_back(RsError{stats_.lines, std::move(reason)});
}

void RedSwallowParser::parse_line(std::string_view line) {
  ++stats_.lines;
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  std::string_view t = trim(line);
  if (t.empty()) return;
  if (t.front() == '#') {
    std::string_view body = t.substr(1);
    if (!body.empty() && body.front() == ' ') body.remove_prefix(1);
    parse_hash_line(body);
  } else if (starts_with(t, "chlog")) {
    parse_chlog(t);
  } else {
    for (unsigned char c : t) {
      if (c < 0x20 && c != '\t') {
        error("unrecognised line with control bytes (garbled serial data?)");
        return;
      }
    }
    events_.push_back(RsText{std::string(t)});
  }
}

void RedSwallowParser::parse_hash_line(std::string_view body) {
  auto need_sensor = [&]() -> RsSensorInfo* {
    if (header_.sensors.empty()) {
      error("'" + std::string(body.substr(0, body.find(':'))) + "' before any '# Sensors ID'");
      return nullptr;
    }
    return &header_.sensors.back();
  };
  auto bad = [&](std::string_view field) {
    error("bad value in header field '" + std::string(field) + "': '" + std::string(after_colon(body)) + "'");
  };

  if (body.find("Embedded Redswallow Log") != std::string_view::npos) {
    header_ = RsHeader{};
    header_.dialect = starts_with(body, "Chirp") ? RsDialect::kChirp : RsDialect::kTdk;
    banner_seen_ = true;
  } else if (starts_with(body, "sample rate:")) {
    double v = 0;
    if (!parse_num(after_colon(body, "S/s"), v)) return bad("sample rate");
    header_.sample_rate_sps = std::isinf(v) ? std::nullopt : std::optional<double>(v);
  } else if (starts_with(body, "Decimation factor:")) {
    int v = 0;
    if (!parse_num(after_colon(body), v) || v < 1) return bad("Decimation factor");
    header_.decimation = v;
  } else if (starts_with(body, "Content:")) {
    auto v = after_colon(body);
    if (v == "iq") {
      header_.content = RsContent::kIq;
    } else if (v == "amp") {
      header_.content = RsContent::kAmp;
    } else {
      return bad("Content");
    }
  } else if (starts_with(body, "Sensors ID:")) {
    int v = 0;
    if (!parse_num(after_colon(body), v) || v < 0) return bad("Sensors ID");
    RsSensorInfo info;
    info.id = v;
    header_.sensors.push_back(std::move(info));
  } else if (starts_with(body, "Sensors FOP:")) {
    uint32_t v = 0;
    if (!parse_num(after_colon(body, "Hz"), v)) return bad("Sensors FOP");
    if (auto* s = need_sensor()) s->fop_hz = v;
  } else if (starts_with(body, "Sensors NB Samples:")) {
    int v = 0;
    if (!parse_num(after_colon(body), v) || v < 0) return bad("Sensors NB Samples");
    if (auto* s = need_sensor()) s->nb_samples = v;
  } else if (starts_with(body, "Sensors NB First samples skipped:")) {
    int v = 0;
    if (!parse_num(after_colon(body), v) || v < 0) return bad("Sensors NB First samples skipped");
    if (auto* s = need_sensor()) s->first_skipped = v;
  } else if (starts_with(body, "header,")) {
    std::vector<double> labels;
    std::size_t q_count = 0;
    std::size_t pos = 0;
    while (pos != std::string_view::npos) {
      auto comma = body.find(',', pos);
      auto field = trim(body.substr(pos, comma == std::string_view::npos ? comma : comma - pos));
      pos = comma == std::string_view::npos ? comma : comma + 1;
      if (starts_with(field, "idata_")) {
        double cm = 0;
        if (!parse_num(field.substr(6), cm)) return error("bad column label '" + std::string(field) + "'");
        labels.push_back(cm);
      } else if (starts_with(field, "qdata_")) {
        ++q_count;
      }
    }
    if (labels.size() != q_count) {
      return error("column line has " + std::to_string(labels.size()) + " idata but " + std::to_string(q_count) +
                   " qdata columns");
    }
    // The column line follows its sensor's block; an older log may print it once for all.
    for (auto& s : header_.sensors)
      if (s.range_cm.empty() || &s == &header_.sensors.back()) s.range_cm = labels;
  } else {
    events_.push_back(RsComment{std::string(body)});
    return;
  }
  if (!banner_seen_ && !starts_with(body, "header,")) {
    // Header fields without the banner line: accept, but the dialect stays the default.
    banner_seen_ = true;
  }
  events_.push_back(RsHeaderUpdate{});
}

void RedSwallowParser::parse_chlog(std::string_view line) {
  static constexpr const char* kNames[] = {
      "header", "log ID", "time", "tx_id", "rx_id", "range", "intensity", "target_detected", "insertionAnnotation"};
  RsRecord r;
  std::vector<std::string_view> fields;
  fields.reserve(700);
  std::size_t pos = 0;
  while (true) {
    auto comma = line.find(',', pos);
    fields.push_back(line.substr(pos, comma == std::string_view::npos ? comma : comma - pos));
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  if (trim(fields[0]) != "chlog") return error("first field is not 'chlog'");
  if (fields.size() < 9) {
    return error("chlog line has " + std::to_string(fields.size()) + " fields, needs at least 9");
  }
  auto bad = [&](std::size_t k) {
    error("bad " + std::string(kNames[k]) + " field '" + std::string(trim(fields[k])) + "'");
  };
  uint32_t detected = 0;
  if (!parse_num(fields[1], r.log_id)) return bad(1);
  if (!parse_num(fields[2], r.time_s) || !std::isfinite(r.time_s)) return bad(2);
  if (!parse_num(fields[3], r.tx_id) || r.tx_id < 0) return bad(3);
  if (!parse_num(fields[4], r.rx_id) || r.rx_id < 0) return bad(4);
  if (!parse_num(fields[5], r.range_cm)) return bad(5);
  if (!parse_num(fields[6], r.amplitude)) return bad(6);
  if (!parse_num(fields[7], detected) || detected > 1) return bad(7);
  if (!parse_num(fields[8], r.annotation)) return bad(8);
  r.detected = detected == 1;

  std::size_t nvals = fields.size() - 9;
  if (nvals % 2 != 0) {
    return error("chlog line has an odd number (" + std::to_string(nvals) + ") of I/Q values: truncated or garbled");
  }
  std::size_t n = nvals / 2;
  if (const auto* s = header_.sensor(r.rx_id); s && !s->range_cm.empty() && s->range_cm.size() != n) {
    return error("chlog line has " + std::to_string(n) + " samples, header declares " +
                 std::to_string(s->range_cm.size()) + " for sensor " + std::to_string(r.rx_id));
  }
  r.iq.resize(n);
  const bool amp = header_.content == RsContent::kAmp;
  for (std::size_t k = 0; k < nvals; ++k) {
    int v = 0;
    if (!parse_num(fields[9 + k], v)) {
      return error("bad " + std::string(k < n ? "I" : "Q") + " value #" + std::to_string(k % n) + ": '" +
                   std::string(trim(fields[9 + k])) + "'");
    }
    if (amp ? (v < 0 || v > 65535) : (v < -32768 || v > 32767)) {
      return error(std::string(k < n ? "I" : "Q") + " value #" + std::to_string(k % n) + " = " + std::to_string(v) +
                   " is outside the sample range");
    }
    if (k < n) {
      r.iq[k].i = static_cast<int16_t>(static_cast<uint16_t>(v));  // amp: stored bit-for-bit
    } else {
      r.iq[k - n].q = static_cast<int16_t>(v);
    }
  }
  ++stats_.records;
  events_.push_back(std::move(r));
}

std::vector<double> rs_range_labels(double max_range_mm, int nb_samples, int first_skipped, int decimation) {
  std::vector<double> out;
  for (int k = first_skipped; k < nb_samples; k += decimation) {
    // Same arithmetic as ch_log_init (float numerator, double denominator), then "%0.1f".
    float cm = static_cast<float>(static_cast<float>(max_range_mm) * static_cast<float>(k + 1) / (nb_samples * 10.0));
    out.push_back(std::round(static_cast<double>(cm) * 10.0) / 10.0);
  }
  return out;
}

double rs_kit_time_s(uint64_t timestamp_us) {
  float t = static_cast<float>(static_cast<uint32_t>(timestamp_us >> 32)) * 4294967296.0f +
            static_cast<float>(static_cast<uint32_t>(timestamp_us & 0xffffffffu));
  t /= 1000000.0f;
  return static_cast<double>(t);
}

void rs_write_header(std::string& out, const RsHeader& h) {
  const char* nl = eol(h.dialect);
  out += h.dialect == RsDialect::kTdk ? "# TDK InvenSense Embedded Redswallow Log"
                                      : "# Chirp Microsystems Embedded Redswallow Log";
  out += nl;
  out += "# sample rate: ";
  if (h.sample_rate_sps) {
    append_fixed(out, *h.sample_rate_sps, 2);
  } else {
    out += "inf";
  }
  out += " S/s";
  out += nl;
  out += "# Decimation factor: ";
  append_int(out, h.decimation);
  out += nl;
  out += h.content == RsContent::kIq ? "# Content: iq" : "# Content: amp";
  out += nl;
  for (const auto& s : h.sensors) {
    out += "# Sensors ID: ";
    append_int(out, s.id);
    out += nl;
    out += "# Sensors FOP: ";
    append_int(out, s.fop_hz);
    out += " Hz";
    out += nl;
    out += "# Sensors NB Samples: ";
    append_int(out, s.nb_samples);
    out += nl;
    out += "# Sensors NB First samples skipped: ";
    append_int(out, s.first_skipped);
    out += nl;
    out +=
        "# header, log ID, time [s], tx_id, rx_id, range [cm], intensity [a.u.], target_detected, "
        "insertionAnnotation";
    for (const char* prefix : {", idata_", ", qdata_"}) {
      for (double cm : s.range_cm) {
        out += prefix;
        append_fixed(out, cm, 1);
      }
    }
    out += nl;
  }
}

void rs_write_record(std::string& out, const RsRecord& r, RsDialect dialect, RsContent content) {
  out += "chlog, ";
  append_int(out, r.log_id);
  out += ", ";
  append_fixed(out, r.time_s, 6);
  out += ", ";
  append_int(out, r.tx_id);
  out += ", ";
  append_int(out, r.rx_id);
  out += ", ";
  append_fixed(out, r.range_cm, 1);
  out += ", ";
  append_int(out, r.amplitude);
  out += r.detected ? ", 1, " : ", 0, ";
  append_int(out, r.annotation);
  const bool amp = content == RsContent::kAmp;
  for (const auto& s : r.iq) {
    out += ", ";
    append_int(out, amp ? static_cast<int>(static_cast<uint16_t>(s.i)) : static_cast<int>(s.i));
  }
  for (const auto& s : r.iq) {
    out += ", ";
    append_int(out, static_cast<int>(s.q));
  }
  out += eol(dialect);
}

}  // namespace rig::protocols
