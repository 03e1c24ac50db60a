#include "protocols/evalkit.hpp"

#include <charconv>
#include <cstring>

namespace rig::protocols::evalkit {
namespace {

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  std::size_t pos = 0;
  while (pos <= s.size()) {
    auto e = s.find(sep, pos);
    if (e == std::string_view::npos) e = s.size();
    if (e > pos) out.push_back(s.substr(pos, e - pos));
    pos = e + 1;
  }
  return out;
}

// The words of a line: split at spaces, tabs and carriage returns (a '\r' inside a line is a
// separator, not part of a word, so a word never changes when its line is printed again).
std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t pos = 0;
  while (pos < s.size()) {
    const auto b = s.find_first_not_of(" \t\r", pos);
    if (b == std::string_view::npos) break;
    auto e = s.find_first_of(" \t\r", b);
    if (e == std::string_view::npos) e = s.size();
    out.push_back(s.substr(b, e - b));
    pos = e;
  }
  return out;
}

template <class T>
bool num(std::string_view s, T& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

EvalKitError bad(std::string why) {
  return {ErrorCode::kBadArgument, std::move(why)};
}

char sensor_letter(int id) {
  return static_cast<char>('A' + id);
}
int sensor_id(char c) {
  return (c >= 'A' && c <= 'H') ? c - 'A' : -1;
}

// key=value arguments; returns an error naming the token.
template <class F>
std::optional<EvalKitError> each_arg(const std::vector<std::string_view>& tok, F&& f) {
  for (std::size_t i = 1; i < tok.size(); ++i) {
    const auto eq = tok[i].find('=');
    if (eq == std::string_view::npos || eq == 0) return bad("expected key=value, got '" + std::string(tok[i]) + "'");
    if (auto e = f(tok[i].substr(0, eq), tok[i].substr(eq + 1))) return e;
  }
  return std::nullopt;
}

template <class T>
std::optional<EvalKitError> int_arg(std::string_view k, std::string_view v, T lo, T hi, std::optional<T>& dst) {
  T x{};
  if (!num(v, x) || x < lo || x > hi) {
    return bad(std::string(k) + "=" + std::string(v) + " is not an integer in [" + std::to_string(lo) + ", " +
               std::to_string(hi) + "]");
  }
  dst = x;
  return std::nullopt;
}

void put16(std::string& o, uint16_t v) {
  o += static_cast<char>(v & 0xff);
  o += static_cast<char>(v >> 8);
}
void put32(std::string& o, uint32_t v) {
  for (int i = 0; i < 4; ++i) o += static_cast<char>((v >> (8 * i)) & 0xff);
}
void put64(std::string& o, uint64_t v) {
  for (int i = 0; i < 8; ++i) o += static_cast<char>((v >> (8 * i)) & 0xff);
}
uint64_t get(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return v;
}

}  // namespace

std::variant<Command, EvalKitError> parse_command(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.size() > kMaxLine) return EvalKitError{ErrorCode::kLineTooLong, "line longer than 80 characters"};
  if (line.empty() || line[0] != '!') return EvalKitError{ErrorCode::kUnknownCommand, "commands start with '!'"};
  const auto tok = words(line);
  if (tok.empty()) return EvalKitError{ErrorCode::kUnknownCommand, "empty command"};
  const std::string_view w = tok[0].substr(1);
  auto no_args = [&](Command c) -> std::variant<Command, EvalKitError> {
    if (tok.size() > 1) return bad("!" + std::string(w) + " takes no arguments");
    return c;
  };
  if (w == "hello") return no_args(Hello{});
  if (w == "once") return no_args(Once{});
  if (w == "stop") return no_args(Stop{});
  if (w == "status") return no_args(Status{});
  if (w == "timing") return no_args(Timing{});
  if (w == "mode") {
    if (tok.size() != 2 || (tok[1] != "text" && tok[1] != "binary")) return bad("usage: !mode text|binary");
    return Command{Mode{tok[1] == "binary"}};
  }
  if (w == "cfg") {
    Configure c;
    if (tok.size() < 2) return bad("!cfg needs at least one key=value");
    auto e = each_arg(tok, [&](std::string_view k, std::string_view v) -> std::optional<EvalKitError> {
      if (k == "odr") {
        if (auto r = int_arg(k, v, 2, 8, c.odr_div)) return r;
        if (*c.odr_div != 2 && *c.odr_div != 4 && *c.odr_div != 8) return bad("odr must be 2, 4 or 8 (f_op/2, /4, /8)");
        return std::nullopt;
      }
      if (k == "samples") return int_arg(k, v, 1, kRsMaxSamples, c.samples);
      if (k == "first") return int_arg(k, v, 0, 339, c.first);
      if (k == "count") return int_arg(k, v, 0, kRsMaxSamples, c.count);
      if (k == "txcycles") return int_arg(k, v, 1, 200, c.tx_cycles);
      if (k == "pretrig") {
        std::optional<int> p;
        if (auto r = int_arg(k, v, 0, 1, p)) return r;
        c.pretrigger = *p == 1;
        return std::nullopt;
      }
      return bad("unknown key '" + std::string(k) + "' (odr, samples, first, count, txcycles, pretrig)");
    });
    if (e) return *e;
    return Command{c};
  }
  if (w == "seq") {
    if (tok.size() != 2) return bad("usage: !seq AB,BA[@gap_us],...");
    Sequence s;
    for (auto item : split(tok[1], ',')) {
      Slot slot;
      auto at = item.find('@');
      auto pair = item.substr(0, at);
      if (pair.size() != 2 || sensor_id(pair[0]) < 0 || sensor_id(pair[1]) < 0) {
        return bad("slot '" + std::string(item) + "': expected two sensor letters A-H, e.g. AB");
      }
      slot.tx = sensor_id(pair[0]);
      slot.rx = sensor_id(pair[1]);
      if (at != std::string_view::npos && (!num(item.substr(at + 1), slot.gap_us) || slot.gap_us == 0)) {
        return bad("slot '" + std::string(item) + "': gap must be a positive number of microseconds");
      }
      s.slots.push_back(slot);
    }
    if (s.slots.empty() || s.slots.size() > 16) return bad("a sequence has 1 to 16 slots");
    return Command{s};
  }
  if (w == "start") {
    Start s;
    auto e = each_arg(tok, [&](std::string_view k, std::string_view v) -> std::optional<EvalKitError> {
      if (k == "count") return int_arg<uint32_t>(k, v, 1, 4000000000u, s.count);
      if (k == "period") return int_arg<uint32_t>(k, v, 1, 4000000000u, s.period_us);
      return bad("unknown key '" + std::string(k) + "' (count, period)");
    });
    if (e) return *e;
    return Command{s};
  }
  return EvalKitError{ErrorCode::kUnknownCommand, "unknown command '" + std::string(tok[0]) + "'"};
}

std::string format_command(const Command& c) {
  struct V {
    std::string operator()(const Hello&) { return "!hello"; }
    std::string operator()(const Once&) { return "!once"; }
    std::string operator()(const Stop&) { return "!stop"; }
    std::string operator()(const Status&) { return "!status"; }
    std::string operator()(const Timing&) { return "!timing"; }
    std::string operator()(const Mode& m) { return m.binary ? "!mode binary" : "!mode text"; }
    std::string operator()(const Configure& c) {
      std::string s = "!cfg";
      if (c.odr_div) s += " odr=" + std::to_string(*c.odr_div);
      if (c.samples) s += " samples=" + std::to_string(*c.samples);
      if (c.first) s += " first=" + std::to_string(*c.first);
      if (c.count) s += " count=" + std::to_string(*c.count);
      if (c.tx_cycles) s += " txcycles=" + std::to_string(*c.tx_cycles);
      if (c.pretrigger) s += std::string(" pretrig=") + (*c.pretrigger ? "1" : "0");
      return s;
    }
    std::string operator()(const Sequence& q) {
      std::string s = "!seq ";
      for (std::size_t i = 0; i < q.slots.size(); ++i) {
        if (i) s += ',';
        s += sensor_letter(q.slots[i].tx);
        s += sensor_letter(q.slots[i].rx);
        if (q.slots[i].gap_us) s += "@" + std::to_string(q.slots[i].gap_us);
      }
      return s;
    }
    std::string operator()(const Start& st) {
      std::string s = "!start";
      if (st.count) s += " count=" + std::to_string(*st.count);
      if (st.period_us) s += " period=" + std::to_string(*st.period_us);
      return s;
    }
  };
  return std::visit(V{}, c);
}

std::string format_reply(const Reply& r) {
  struct V {
    std::string operator()(const HelloReply& h) {
      std::string s = "#rig hello proto=" + std::to_string(kProtocolVersion) + " fw=" + h.firmware +
                      " sensors=" + std::to_string(h.sensors.size()) + " fop=";
      for (std::size_t i = 0; i < h.sensors.size(); ++i) {
        s += (i ? "," : "") + std::string(1, sensor_letter(h.sensors[i].first)) + ":" +
             std::to_string(h.sensors[i].second);
      }
      return s;
    }
    std::string operator()(const OkReply& o) { return "#rig ok " + o.what; }
    std::string operator()(const ErrReply& e) {
      return "#rig err " + std::to_string(static_cast<int>(e.code)) + " " + e.text;
    }
    std::string operator()(const StatusReply& s) {
      return "#rig status state=" + std::string(s.running ? "run" : "idle") + " log_id=" + std::to_string(s.log_id) +
             " records=" + std::to_string(s.records) + " overruns=" + std::to_string(s.overruns) +
             " odr=" + std::to_string(s.odr_div) + " samples=" + std::to_string(s.samples) +
             " first=" + std::to_string(s.first) + " count=" + std::to_string(s.count) +
             " mode=" + (s.binary ? "binary" : "text") + " fault=" + (s.fault.empty() ? "none" : s.fault);
    }
    std::string operator()(const TimingReply& t) {
      return "#rig timing min_gap_us=" + std::to_string(t.min_gap_us) +
             " overhead_us=" + std::to_string(t.overhead_us) + " link_Bps=" + std::to_string(t.link_bytes_per_s) +
             " record_bytes=" + std::to_string(t.record_bytes);
    }
    std::string operator()(const DoneReply& d) { return "#rig done records=" + std::to_string(d.records); }
  };
  return std::visit(V{}, r);
}

std::optional<Reply> parse_reply(std::string_view line) {
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n' || line.back() == ' ')) line.remove_suffix(1);
  if (!line.empty() && line[0] == '#') line.remove_prefix(1);
  if (line.substr(0, 4) != "rig ") return std::nullopt;
  const auto tok = words(line.substr(4));
  if (tok.empty()) return std::nullopt;
  auto kv = [&](std::string_view key) -> std::string_view {
    for (auto t : tok)
      if (t.size() > key.size() && t.substr(0, key.size()) == key && t[key.size()] == '=')
        return t.substr(key.size() + 1);
    return {};
  };
  // A field that is missing, not a whole number, or beyond its type reads 0 (from_chars leaves a
  // prefix's value behind when the rest of the token is not a number).
  auto u64 = [&](std::string_view key) {
    uint64_t v = 0;
    return num(kv(key), v) ? v : 0;
  };
  auto u32 = [&](std::string_view key) {
    const uint64_t v = u64(key);
    return v <= UINT32_MAX ? static_cast<uint32_t>(v) : 0u;
  };
  auto i32 = [&](std::string_view key) {
    const uint64_t v = u64(key);
    return v <= INT32_MAX ? static_cast<int>(v) : 0;
  };
  if (tok[0] == "ok" && tok.size() >= 2) return OkReply{std::string(tok[1])};
  if (tok[0] == "err" && tok.size() >= 2) {
    int code = 0;
    if (!num(tok[1], code)) return std::nullopt;
    const auto p = line.find(tok[1]) + tok[1].size();
    std::string text = p < line.size() ? std::string(line.substr(p + 1)) : std::string();
    return ErrReply{static_cast<ErrorCode>(code), text};
  }
  if (tok[0] == "hello") {
    HelloReply h;
    h.firmware = std::string(kv("fw"));
    for (auto item : split(kv("fop"), ',')) {
      uint32_t f = 0;
      if (item.size() > 2 && item[1] == ':' && num(item.substr(2), f)) h.sensors.emplace_back(sensor_id(item[0]), f);
    }
    return h;
  }
  if (tok[0] == "status") {
    StatusReply s;
    s.running = kv("state") == "run";
    s.log_id = u32("log_id");
    s.records = u64("records");
    s.overruns = u64("overruns");
    s.odr_div = i32("odr");
    s.samples = i32("samples");
    s.first = i32("first");
    s.count = i32("count");
    s.binary = kv("mode") == "binary";
    s.fault = kv("fault") == "none" ? "" : std::string(kv("fault"));
    return s;
  }
  if (tok[0] == "timing") {
    return TimingReply{u32("min_gap_us"), u32("overhead_us"), u32("link_Bps"), u32("record_bytes")};
  }
  if (tok[0] == "done") return DoneReply{u64("records")};
  return std::nullopt;
}

uint16_t crc16_ccitt(const uint8_t* d, std::size_t n, uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i) {
    crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(d[i]) << 8));
    for (int b = 0; b < 8; ++b) crc = static_cast<uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1);
  }
  return crc;
}

void encode_frame(std::string& out, const BinaryRecord& r) {
  const std::size_t start = out.size();
  out += static_cast<char>(kFrameMagic0);
  out += static_cast<char>(kFrameMagic1);
  out += static_cast<char>(kFrameVersion);
  out += static_cast<char>(kFrameRecord);
  put16(out, static_cast<uint16_t>(24 + 4 * r.iq.size()));
  out += static_cast<char>(r.log_id);
  out += static_cast<char>(r.slot);
  out += static_cast<char>(r.tx_id);
  out += static_cast<char>(r.rx_id);
  put64(out, r.time_us);
  put32(out, r.range_q5);
  put16(out, r.amplitude);
  put16(out, r.first);
  put16(out, static_cast<uint16_t>(r.iq.size()));
  put16(out, 0);  // reserved
  for (const auto& s : r.iq) {
    put16(out, static_cast<uint16_t>(s.q));
    put16(out, static_cast<uint16_t>(s.i));
  }
  const auto* p = reinterpret_cast<const uint8_t*>(out.data() + start + 2);
  put16(out, crc16_ccitt(p, out.size() - start - 2));
}

void KitStreamDecoder::feed(std::string_view bytes) {
  buf_.append(bytes);
  parse();
}

std::optional<KitStreamDecoder::Item> KitStreamDecoder::poll() {
  if (out_pos_ >= out_.size()) {
    out_.clear();
    out_pos_ = 0;
    return std::nullopt;
  }
  return std::move(out_[out_pos_++]);
}

namespace {
constexpr std::size_t kMaxTextLine = 64 * 1024;  ///< a longer "line" is garbage
}  // namespace

// Each step consumes what it can at pos_ and returns false when it needs more bytes.

// Neither text nor a frame start: skip to the next frame magic or line end. A run that reaches
// the end of what arrived goes on with the next bytes and is reported once it ends, so the items
// do not depend on how the bytes were split.
bool KitStreamDecoder::skip_garbage(const uint8_t* b, std::size_t avail) {
  std::size_t k = garbage_run_ > 0 ? 0 : 1;
  while (k < avail && b[k] != kFrameMagic0 && b[k] != '\n') ++k;
  pos_ += k;
  garbage_run_ += k;
  if (k == avail) return false;
  ++resyncs_;
  out_.push_back(Garbage{std::to_string(garbage_run_) + " byte(s) of garbage skipped"});
  garbage_run_ = 0;
  return true;
}

bool KitStreamDecoder::take_frame(const uint8_t* b, std::size_t avail) {
  if (avail < 2) return false;
  if (b[1] != kFrameMagic1) {
    ++resyncs_;
    out_.push_back(Garbage{"0xA5 not followed by 0x5A: resynchronising"});
    ++pos_;
    return true;
  }
  if (avail < 6) return false;
  const std::size_t len = get(b + 4, 2);
  if (b[2] != kFrameVersion || b[3] != kFrameRecord || len > kMaxPayload || len < 24) {
    ++resyncs_;
    out_.push_back(Garbage{"frame header with version " + std::to_string(b[2]) + ", type " + std::to_string(b[3]) +
                           ", length " + std::to_string(len) + ": resynchronising"});
    pos_ += 2;
    return true;
  }
  if (avail < 6 + len + 2) return false;
  const uint16_t crc = static_cast<uint16_t>(get(b + 6 + len, 2));
  if (crc16_ccitt(b + 2, 4 + len) != crc) {
    ++crc_errors_;
    ++resyncs_;
    out_.push_back(Garbage{"frame CRC mismatch: dropped"});
    pos_ += 2;
    return true;
  }
  pos_ += 6 + len + 2;
  const uint8_t* p = b + 6;
  BinaryRecord r;
  r.log_id = p[0];
  r.slot = p[1];
  r.tx_id = p[2];
  r.rx_id = p[3];
  r.time_us = get(p + 4, 8);
  r.range_q5 = static_cast<uint32_t>(get(p + 12, 4));
  r.amplitude = static_cast<uint16_t>(get(p + 16, 2));
  r.first = static_cast<uint16_t>(get(p + 18, 2));
  const std::size_t n = get(p + 20, 2);
  if (24 + 4 * n != len) {
    ++resyncs_;
    out_.push_back(Garbage{"frame sample count disagrees with its length: dropped"});
    return true;
  }
  r.iq.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    r.iq[k].q = static_cast<int16_t>(get(p + 24 + 4 * k, 2));
    r.iq[k].i = static_cast<int16_t>(get(p + 26 + 4 * k, 2));
  }
  out_.push_back(Frame{std::move(r)});
  return true;
}

namespace {
// The end of the text at b: the first '\n' or frame magic (0xA5 0x5A), or avail when neither
// came yet; `torn` says it is a frame. `wait`: a 0xA5 is the last byte, the next one tells.
struct LineEnd {
  std::size_t at;
  bool newline, torn, wait;
};
LineEnd line_end(const uint8_t* b, std::size_t avail) {
  const void* nl = std::memchr(b, '\n', avail);
  const std::size_t scan = nl ? static_cast<std::size_t>(static_cast<const uint8_t*>(nl) - b) : avail;
  const uint8_t* magic = static_cast<const uint8_t*>(std::memchr(b, kFrameMagic0, scan));
  while (magic && magic + 1 < b + avail && magic[1] != kFrameMagic1)
    magic = static_cast<const uint8_t*>(std::memchr(magic + 1, kFrameMagic0, scan - (magic + 1 - b)));
  if (magic && magic + 1 == b + avail) return {static_cast<std::size_t>(magic - b), false, false, true};
  if (magic) return {static_cast<std::size_t>(magic - b), false, true, false};
  return {scan, nl != nullptr, false, false};
}
}  // namespace

// A text line longer than kMaxTextLine is one garbage item however it arrived: whole, or in
// pieces that are dropped as they come (long_line_) until its '\n' or a frame ends it.
bool KitStreamDecoder::end_long_line(std::size_t consumed) {
  pos_ += consumed;
  long_line_ = false;
  ++resyncs_;
  out_.push_back(Garbage{"text line longer than 64 kB: dropped"});
  return true;
}

bool KitStreamDecoder::skip_long_line(const uint8_t* b, std::size_t avail) {
  const LineEnd e = line_end(b, avail);
  if (e.wait) {
    pos_ += e.at;  // keep the 0xA5
    return false;
  }
  if (e.torn || e.newline) return end_long_line(e.at + (e.newline ? 1 : 0));  // a frame after it is kept
  pos_ += avail;
  return false;
}

bool KitStreamDecoder::take_line(const uint8_t* b, std::size_t avail) {
  const LineEnd e = line_end(b, avail);
  if (e.at > kMaxTextLine) {
    if (e.wait || (!e.torn && !e.newline)) {  // more of it to come: drop what is here
      long_line_ = true;
      pos_ += e.at;
      return false;
    }
    return end_long_line(e.at + (e.newline ? 1 : 0));
  }
  if (e.wait) return false;
  // A frame magic inside the line: the kit never prints it in text, so the line was torn (a
  // reset mid-line) and the frame after it is kept.
  if (e.torn) {
    ++resyncs_;
    out_.push_back(Garbage{"text line torn by a frame: " + std::to_string(e.at) + " byte(s) dropped"});
    pos_ += e.at;
    return true;
  }
  if (!e.newline) return false;
  pos_ += e.at + 1;
  std::string text(reinterpret_cast<const char*>(b), e.at);
  if (!text.empty() && text.back() == '\r') text.pop_back();
  out_.push_back(Line{std::move(text)});
  return true;
}

void KitStreamDecoder::parse() {
  for (bool more = true; more && pos_ < buf_.size();) {
    const auto* b = reinterpret_cast<const uint8_t*>(buf_.data()) + pos_;
    const std::size_t avail = buf_.size() - pos_;
    const bool printable = (b[0] >= 0x20 && b[0] < 0x7f) || b[0] == '\r' || b[0] == '\n' || b[0] == '\t';
    if (long_line_)
      more = skip_long_line(b, avail);
    else if (garbage_run_ > 0 || (!printable && b[0] != kFrameMagic0))
      more = skip_garbage(b, avail);
    else if (b[0] == kFrameMagic0)
      more = take_frame(b, avail);
    else
      more = take_line(b, avail);
  }
  if (pos_ > 0 && (pos_ >= buf_.size() || pos_ > 1 << 16)) {
    buf_.erase(0, pos_);
    pos_ = 0;
  }
}

RsRecord to_rs_record(const BinaryRecord& b) {
  RsRecord r;
  r.log_id = b.log_id;
  r.time_s = rs_kit_time_s(b.time_us);
  r.tx_id = b.tx_id;
  r.rx_id = b.rx_id;
  r.detected = b.range_q5 != 0xFFFFFFFF;
  r.range_cm = b.range_q5 / 320.0;
  r.amplitude = b.amplitude;
  r.annotation = b.slot;
  r.iq = b.iq;
  return r;
}

}  // namespace rig::protocols::evalkit
