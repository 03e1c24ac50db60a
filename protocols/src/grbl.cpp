#include "protocols/grbl.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace rig::protocols::grbl {

const char* error_text(int c) {
  switch (c) {
    case 1:
      return "G-code words consist of a letter and a value. Letter was not found.";
    case 2:
      return "Numeric value format is not valid or missing an expected value.";
    case 3:
      return "Grbl '$' system command was not recognized or supported.";
    case 4:
      return "Negative value received for an expected positive value.";
    case 5:
      return "Homing cycle is not enabled via settings.";
    case 7:
      return "EEPROM read failed. Reset and restored to default values.";
    case 8:
      return "Grbl '$' command cannot be used unless Grbl is IDLE.";
    case 9:
      return "G-code locked out during alarm or jog state.";
    case 10:
      return "Soft limits cannot be enabled without homing also enabled.";
    case 11:
      return "Max characters per line exceeded. Line was not processed and executed.";
    case 15:
      return "Jog target exceeds machine travel. Command ignored.";
    case 16:
      return "Jog command with no '=' or contains prohibited g-code.";
    case 20:
      return "Unsupported or invalid g-code command found in block.";
    case 21:
      return "More than one g-code command from same modal group found in block.";
    case 22:
      return "Feed rate has not yet been set or is undefined.";
    case 23:
      return "G-code command in block requires an integer value.";
    case 24:
      return "Two G-code commands that both require the use of the XYZ axis words were detected in the block.";
    case 25:
      return "A G-code word was repeated in the block.";
    case 26:
      return "A G-code command implicitly or explicitly requires XYZ axis words in the block, but none were detected.";
    case 28:
      return "A G-code command was sent, but is missing some required P or L value words in the line.";
    case 36:
      return "Unused value words were found in block.";
    default:
      return "";
  }
}

const char* alarm_text(int c) {
  switch (c) {
    case 1:
      return "Hard limit triggered. Machine position is likely lost due to sudden and immediate halt.";
    case 2:
      return "G-code motion target exceeds machine travel. Machine position safely retained.";
    case 3:
      return "Reset while in motion. Grbl cannot guarantee position. Lost steps are likely.";
    case 6:
      return "Homing fail. Reset during active homing cycle.";
    case 7:
      return "Homing fail. Safety door was opened during active homing cycle.";
    case 8:
      return "Homing fail. Cycle failed to clear limit switch when pulling off.";
    case 9:
      return "Homing fail. Could not find limit switch within search distance.";
    default:
      return "";
  }
}

void LineIntake::reset() {
  line_.clear();
  overflow_ = in_paren_ = in_semicolon_ = false;
}

void LineIntake::feed(std::string_view bytes, std::vector<Item>& out) {
  for (char ch : bytes) {
    const auto b = static_cast<uint8_t>(ch);
    if (is_realtime(b)) {
      out.emplace_back(std::in_place_type<Realtime>, Realtime{b});
      continue;
    }
    if (b == '\n' || b == '\r') {
      out.emplace_back(std::in_place_type<Line>, Line{line_, overflow_});
      reset();
      continue;
    }
    if (in_semicolon_) continue;
    if (in_paren_) {
      if (b == ')') in_paren_ = false;
      continue;
    }
    if (b <= ' ' || b == '/') continue;
    if (b == '(') {
      in_paren_ = true;
      continue;
    }
    if (b == ';') {
      in_semicolon_ = true;
      continue;
    }
    if (line_.size() >= kLineBuffer - 1) {
      overflow_ = true;
      continue;
    }
    line_ += (b >= 'a' && b <= 'z') ? static_cast<char>(b - 'a' + 'A') : static_cast<char>(b);
  }
}

std::variant<std::vector<Word>, int> parse_words(std::string_view s) {
  std::vector<Word> w;
  std::size_t i = 0;
  while (i < s.size()) {
    const char letter = s[i];
    if (letter < 'A' || letter > 'Z') return err::kExpectedCommandLetter;
    ++i;
    // read_float: optional sign, digits, at most one '.', at least one digit.
    std::size_t j = i;
    if (j < s.size() && (s[j] == '+' || s[j] == '-')) ++j;
    std::size_t digits = 0;
    bool dot = false, frac_digits = false;
    while (j < s.size() && ((s[j] >= '0' && s[j] <= '9') || (s[j] == '.' && !dot))) {
      if (s[j] == '.') {
        dot = true;
      } else {
        ++digits;
        frac_digits = frac_digits || dot;
      }
      ++j;
    }
    if (digits == 0) return err::kBadNumberFormat;
    std::string num(s.substr(i, j - i));
    if (!num.empty() && num[0] == '+') num.erase(0, 1);
    double v = 0;
    auto [p, ec] = std::from_chars(num.data(), num.data() + num.size(), v);
    if (ec != std::errc()) return err::kBadNumberFormat;
    w.push_back({letter, v, frac_digits});
    i = j;
  }
  return w;
}

std::string format_number(double v, int d) {
  std::string s;
  if (v < 0) {
    s += '-';
    v = -v;
  }
  double scale = 1;
  for (int k = 0; k < d; ++k) scale *= 10;
  if (!(v * scale + 0.5 < 1.8e19)) {  // beyond any travel Grbl reports (or not a number): printf's digits
    char buf[400];
    std::snprintf(buf, sizeof buf, "%.*f", d, v);
    return s + buf;
  }
  const auto n = static_cast<uint64_t>(v * scale + 0.5);
  const uint64_t ip = n / static_cast<uint64_t>(scale), fp = n % static_cast<uint64_t>(scale);
  s += std::to_string(ip);
  if (d > 0) {
    std::string f = std::to_string(fp);
    s += '.';
    s += std::string(static_cast<std::size_t>(d) - f.size(), '0') + f;
  }
  return s;
}

std::string format_status(const Status& st) {
  const int cd = st.inches ? 4 : 3, fd = st.inches ? 1 : 0;
  const double k = st.inches ? 1 / 25.4 : 1.0;
  std::string s = "<" + st.state;
  if (st.substate >= 0) s += ":" + std::to_string(st.substate);
  s += st.machine ? "|MPos:" : "|WPos:";
  for (int i = 0; i < 3; ++i) s += (i ? "," : "") + format_number(st.pos[static_cast<std::size_t>(i)] * k, cd);
  if (st.buffer) s += "|Bf:" + std::to_string(st.buffer->first) + "," + std::to_string(st.buffer->second);
  s += "|FS:" + format_number(st.feed * k, fd) + "," + format_number(st.spindle, 0);
  if (!st.pins.empty()) s += "|Pn:" + st.pins;
  if (st.wco) {
    s += "|WCO:";
    for (int i = 0; i < 3; ++i) s += (i ? "," : "") + format_number((*st.wco)[static_cast<std::size_t>(i)] * k, cd);
  }
  if (st.overrides) {
    s += "|Ov:" + std::to_string((*st.overrides)[0]) + "," + std::to_string((*st.overrides)[1]) + "," +
         std::to_string((*st.overrides)[2]);
  }
  return s + ">";
}

namespace {

std::vector<std::string_view> split(std::string_view s, char c) {
  std::vector<std::string_view> v;
  std::size_t p = 0;
  while (true) {
    auto e = s.find(c, p);
    v.push_back(s.substr(p, e == std::string_view::npos ? e : e - p));
    if (e == std::string_view::npos) break;
    p = e + 1;
  }
  return v;
}

bool to_double(std::string_view s, double& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

// Grbl prints buffer counts and override percentages as small unsigned integers (uint8/uint16);
// anything else makes the report malformed.
bool to_count(std::string_view s, int& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size() && v >= 0 && v <= 65535;
}

bool triple(std::string_view s, std::array<double, 3>& out) {
  auto v = split(s, ',');
  if (v.size() < 2 || v.size() > 3) return false;  // 2-axis builds send two values
  out = {0, 0, 0};
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!to_double(v[i], out[i])) return false;
  return true;
}

}  // namespace

std::optional<Status> parse_status(std::string_view line) {
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.remove_suffix(1);
  if (line.size() < 3 || line.front() != '<' || line.back() != '>') return std::nullopt;
  const auto fields = split(line.substr(1, line.size() - 2), '|');
  Status st;
  const auto colon = fields[0].find(':');
  st.state = std::string(fields[0].substr(0, colon));
  if (colon != std::string_view::npos) {
    int sub = 0;
    auto sv = fields[0].substr(colon + 1);
    if (std::from_chars(sv.data(), sv.data() + sv.size(), sub).ec != std::errc()) return std::nullopt;
    st.substate = sub;
  }
  if (st.state.empty()) return std::nullopt;
  bool have_pos = false;
  for (std::size_t i = 1; i < fields.size(); ++i) {
    const auto f = fields[i];
    const auto c = f.find(':');
    if (c == std::string_view::npos) return std::nullopt;
    const auto key = f.substr(0, c), val = f.substr(c + 1);
    if (key == "MPos" || key == "WPos") {
      if (!triple(val, st.pos)) return std::nullopt;
      st.machine = key == "MPos";
      have_pos = true;
    } else if (key == "FS" || key == "F") {
      auto v = split(val, ',');
      if (!to_double(v[0], st.feed)) return std::nullopt;
      if (v.size() > 1 && !to_double(v[1], st.spindle)) return std::nullopt;
    } else if (key == "Bf") {
      auto v = split(val, ',');
      int a = 0, b = 0;
      if (v.size() != 2 || !to_count(v[0], a) || !to_count(v[1], b)) return std::nullopt;
      st.buffer = {a, b};
    } else if (key == "WCO") {
      std::array<double, 3> w{};
      if (!triple(val, w)) return std::nullopt;
      st.wco = w;
    } else if (key == "Ov") {
      auto v = split(val, ',');
      std::array<int, 3> o{};
      if (v.size() != 3) return std::nullopt;
      for (std::size_t k = 0; k < 3; ++k)
        if (!to_count(v[k], o[k])) return std::nullopt;
      st.overrides = o;
    } else if (key == "Pn") {
      st.pins = std::string(val);
    }  // Ln, A and unknown fields are accepted and ignored
  }
  if (!have_pos) return std::nullopt;
  return st;
}

Response classify(std::string_view l) {
  while (!l.empty() && (l.back() == '\r' || l.back() == '\n')) l.remove_suffix(1);
  auto code_after = [&](std::string_view prefix) -> std::optional<int> {
    if (l.substr(0, prefix.size()) != prefix) return std::nullopt;
    int c = 0;
    auto v = l.substr(prefix.size());
    auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), c);
    if (ec != std::errc() || p != v.data() + v.size()) return std::nullopt;
    return c;
  };
  if (l == "ok") return Ok{};
  if (auto c = code_after("error:")) return Error{*c};
  if (auto c = code_after("ALARM:")) return Alarm{*c};
  if (l.substr(0, 5) == "[MSG:" && l.back() == ']') return Message{std::string(l.substr(5, l.size() - 6))};
  if (l.size() > 2 && l.front() == '[' && l.back() == ']') {
    const auto c = l.find(':');
    if (c != std::string_view::npos)
      return Feedback{std::string(l.substr(1, c - 1)), std::string(l.substr(c + 1, l.size() - c - 2))};
  }
  if (l.size() > 1 && l.front() == '<') {
    if (auto s = parse_status(l)) return *s;
  }
  if (l.substr(0, 5) == "Grbl ") {
    const auto sp = l.find(' ', 5);
    return Banner{std::string(l.substr(5, sp == std::string_view::npos ? sp : sp - 5))};
  }
  if (l.size() > 1 && l.front() == '$') {
    const auto eq = l.find('=');
    int n = 0;
    if (eq != std::string_view::npos) {
      auto ns = l.substr(1, eq - 1);
      auto [p, ec] = std::from_chars(ns.data(), ns.data() + ns.size(), n);
      if (ec == std::errc() && p == ns.data() + ns.size()) return Setting{n, std::string(l.substr(eq + 1))};
    }
  }
  if (l.size() > 1 && l.front() == '>') return StartupLine{std::string(l.substr(1))};
  return Unknown{std::string(l)};
}

}  // namespace rig::protocols::grbl
