// Grbl line execution: G-code blocks and '$' system commands (grbl-notes.md §5–7).
#include <cmath>
#include <map>
#include <set>

#include "sim/devices/grbl_device.hpp"

namespace rig::sim {
namespace g = protocols::grbl;

// Returns an error code, 0 for "ok now", or −1 when the ok comes later (planner full, dwell,
// soft-limit alarm).
int GrblDevice::gcode(const std::string& line, bool jog) {
  const auto parsed = g::parse_words(line);
  if (const int* e = std::get_if<int>(&parsed)) return *e;
  const auto& words = std::get<std::vector<g::Word>>(parsed);
  int motion = -1;  // 0, 1 or 80 when given in this block
  bool g4 = false, g53 = false;
  std::optional<bool> units_inch, absolute;
  std::set<int>
      groups;  // modal groups seen: 0 non-modal, 1 motion, 2 plane, 3 distance, 5 feed, 6 units, 12 wcs; 104+ M groups
  std::map<char, double> v;
  for (const auto& w : words) {
    if (w.letter == 'G' || w.letter == 'M') {
      if (w.has_fraction) return g::err::kCommandValueNotInteger;
      const int n = static_cast<int>(w.value);
      int group = -1;
      if (w.letter == 'G') {
        switch (n) {
          case 0:
          case 1:
          case 80:
            if (motion >= 0 && n != 80) return g::err::kAxisCommandConflict;
            motion = n;
            group = 1;
            break;
          case 4:
            g4 = true;
            group = 0;
            break;
          case 53:
            g53 = true;
            group = 0;
            break;
          case 17:
          case 18:
          case 19:
            group = 2;
            break;
          case 90:
          case 91:
            absolute = n == 90;
            group = 3;
            break;
          case 94:
            group = 5;
            break;
          case 20:
          case 21:
            units_inch = n == 20;
            group = 6;
            break;
          case 54:
          case 55:
          case 56:
          case 57:
          case 58:
          case 59:
            group = 12;
            break;
          default:
            return g::err::kUnsupportedCommand;  // incl. G2/G3: arcs are not simulated
        }
        if (jog && !(n == 20 || n == 21 || n == 90 || n == 91 || n == 53)) return g::err::kInvalidJogCommand;
      } else {
        if (jog) return g::err::kInvalidJogCommand;
        if (n == 0 || n == 1 || n == 2 || n == 30)
          group = 104;
        else if (n == 3 || n == 4 || n == 5)
          group = 107;
        else if (n == 8 || n == 9)
          group = 108;
        else
          return g::err::kUnsupportedCommand;
      }
      if (!groups.insert(group).second) return g::err::kModalGroupViolation;
      continue;
    }
    if (std::string("FNPSTXYZIJKLR").find(w.letter) == std::string::npos) return g::err::kUnsupportedCommand;
    if (v.count(w.letter)) return g::err::kWordRepeated;
    if (std::string("FNPST").find(w.letter) != std::string::npos && w.value < 0) return g::err::kNegativeValue;
    if (w.letter == 'T' && w.value > 255) return 38;
    v[w.letter] = w.value;
  }
  if (v.count('N') && v['N'] > 1e7) return 27;
  const bool inch = units_inch.value_or(inches_);
  const double k = inch ? 25.4 : 1.0;
  double feed = v.count('F') ? v['F'] * k : feed_;
  if (jog) {
    if (!v.count('F') || v['F'] == 0) return g::err::kUndefinedFeedRate;
    for (char c : std::string("SPTRIJKL"))
      if (v.count(c)) return g::err::kUnusedWords;
  }
  if (g4 && !v.count('P')) return g::err::kValueWordMissing;
  const bool axes = v.count('X') || v.count('Y') || v.count('Z');
  if (g4 && axes) return g::err::kUnusedWords;
  if (!g4 && v.count('P')) return g::err::kUnusedWords;
  for (char c : std::string("IJKLR"))
    if (v.count(c)) return g::err::kUnusedWords;
  const int mode = motion >= 0 ? motion : (rapid_ ? 0 : 1);
  if (!jog && mode == 80 && axes) return 31;
  if (!jog && mode == 1 && (motion == 1 || axes) && feed <= 0) return g::err::kUndefinedFeedRate;

  const bool abs_mode = absolute.value_or(absolute_) || g53;
  double tx = px_, tz = pz_;
  if (v.count('X')) tx = abs_mode ? v['X'] * k : px_ + v['X'] * k;
  if (v.count('Z')) tz = abs_mode ? v['Z'] * k : pz_ + v['Z'] * k;
  const bool soft = setting(20) != 0;
  const bool beyond = tx > 0 || tx < -travel(0) || tz > 0 || tz < -travel(2);

  if (jog) {
    if (soft && beyond) return g::err::kTravelExceeded;
    if (!axes || (tx == px_ && tz == pz_)) return 0;
    px_ = tx;
    pz_ = tz;
    queue_.push_back({tx, tz, feed, true});
    if (state_ == State::Idle) {
      state_ = State::Jog;
      start_next_block();
    }
    return 0;
  }

  // Modal updates (the block was accepted).
  if (units_inch) inches_ = *units_inch;
  if (absolute) absolute_ = *absolute;
  if (motion == 0 || motion == 1) rapid_ = motion == 0;
  if (v.count('F')) feed_ = feed;
  if (groups.count(104) && v.empty() && !g4) {
    send("[MSG:Pgm End]\r\n");
    return 0;
  }
  if (g4) {
    const double dwell = v['P'];
    line_waiting_ok_ = true;
    on_drained_ = [this, dwell] {
      const uint64_t gen = gen_;
      dwell_timer_.expires_at(time_.at(now() + dwell));
      dwell_timer_.async_wait([this, gen](boost::system::error_code ec) {
        if (ec || gen != gen_) return;
        line_waiting_ok_ = false;
        ok();
        process();
      });
    };
    if (!current_ && queue_.empty()) std::exchange(on_drained_, nullptr)();
    return -1;
  }
  if (!axes || mode == 80) return 0;
  if (soft && beyond) {
    critical_alarm(g::alarm::kSoftLimit);
    line_waiting_ok_ = true;  // the line's ok comes after the reset
    return -1;
  }
  px_ = tx;
  pz_ = tz;
  if (state_ == State::Check) return 0;
  if (tx == (queue_.empty() ? (current_ ? current_->x : mpos()[0]) : queue_.back().x) &&
      tz == (queue_.empty() ? (current_ ? current_->z : mpos()[2]) : queue_.back().z)) {
    return 0;  // zero-length move: nothing planned
  }
  queue_.push_back({tx, tz, mode == 0 ? 0.0 : feed, false});
  if (state_ == State::Idle) {
    state_ = State::Run;
    start_next_block();
  }
  if (queue_.size() + (current_ ? 1 : 0) >= static_cast<std::size_t>(g::kPlannerBlocks)) {
    line_waiting_ok_ = true;
    wait_full_ = true;
    return -1;
  }
  return 0;
}

int GrblDevice::system_command(const std::string& l) {
  const bool idle_or_alarm = state_ == State::Idle || state_ == State::Alarm;
  if (l == "$") {
    send("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]\r\n");
    return 0;
  }
  if (l == "$$") {
    if (state_ == State::Run || state_ == State::Hold) return g::err::kIdleError;
    send(settings_listing());
    return 0;
  }
  if (l == "$G") {
    const double f = inches_ ? feed_ / 25.4 : feed_;
    send(std::string("[GC:G") + (rapid_ ? "0" : "1") + " G54 G17 " + (inches_ ? "G20" : "G21") + " " +
         (absolute_ ? "G90" : "G91") + " G94 M5 M9 T0 F" + g::format_number(f, inches_ ? 1 : 0) + " S0]\r\n");
    return 0;
  }
  if (l == "$#") {
    if (!idle_or_alarm) return g::err::kIdleError;
    const std::string z = inches_ ? "0.0000,0.0000,0.0000" : "0.000,0.000,0.000";
    std::string out;
    for (const char* s : {"G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92"})
      out += std::string("[") + s + ":" + z + "]\r\n";
    out += std::string("[TLO:") + (inches_ ? "0.0000" : "0.000") + "]\r\n[PRB:" + z + ":0]\r\n";
    send(out);
    return 0;
  }
  if (l == "$I") {
    if (!idle_or_alarm) return g::err::kIdleError;
    send("[VER:1.1h.20190830:]\r\n[OPT:V,15,128]\r\n");
    return 0;
  }
  if (l == "$N") {
    if (!idle_or_alarm) return g::err::kIdleError;
    send("$N0=\r\n$N1=\r\n");
    return 0;
  }
  if (l.rfind("$X", 0) == 0) {
    if (l.size() > 2) return g::err::kInvalidStatement;
    if (state_ == State::Alarm) {
      send("[MSG:Caution: Unlocked]\r\n");
      state_ = State::Idle;
    }
    return 0;
  }
  if (l.rfind("$H", 0) == 0) {
    if (l.size() > 2) return g::err::kInvalidStatement;
    if (!idle_or_alarm) return g::err::kIdleError;
    if (setting(22) == 0) return g::err::kSettingDisabled;
    home();
    return -1;
  }
  if (l.rfind("$C", 0) == 0) {
    if (l.size() > 2) return g::err::kInvalidStatement;
    if (state_ == State::Check) {
      send("[MSG:Disabled]\r\nok\r\n");
      soft_reset();
      return -2;  // ok already sent, then the reset's banner
    }
    if (state_ != State::Idle) return g::err::kIdleError;
    state_ = State::Check;
    send("[MSG:Enabled]\r\n");
    return 0;
  }
  if (l.rfind("$J", 0) == 0) {
    if (l.size() < 3 || l[2] != '=') return g::err::kInvalidStatement;
    if (state_ != State::Idle && state_ != State::Jog) return g::err::kIdleError;
    return gcode(l.substr(3), true);
  }
  if (l == "$SLP") {
    if (!idle_or_alarm) return g::err::kIdleError;
    send("ok\r\n[MSG:Sleeping]\r\n");
    state_ = State::Sleep;
    return -2;
  }
  if (l.rfind("$RST=", 0) == 0) {
    if (!idle_or_alarm) return g::err::kIdleError;
    const std::string what = l.substr(5);
    if (what != "$" && what != "#" && what != "*") return g::err::kInvalidStatement;
    if (what != "#") restore_defaults();
    send("[MSG:Restoring defaults]\r\nok\r\n");
    soft_reset();
    return -2;
  }
  if (l.rfind("$N", 0) == 0 && l.size() > 2 && (l[2] == '0' || l[2] == '1') && l.size() > 3 && l[3] == '=') {
    if (state_ != State::Idle) return g::err::kIdleError;
    return 0;  // startup line stored (not replayed by the simulator)
  }
  // $n=value
  std::size_t i = 1;
  while (i < l.size() && std::isdigit(static_cast<unsigned char>(l[i]))) ++i;
  if (i == 1) return g::err::kBadNumberFormat;
  if (i >= l.size() || l[i] != '=') return g::err::kInvalidStatement;
  if (!idle_or_alarm) return g::err::kIdleError;
  const int n = std::stoi(l.substr(1, i - 1));
  const auto words = g::parse_words("X" + l.substr(i + 1));
  if (std::holds_alternative<int>(words)) return g::err::kBadNumberFormat;
  const auto& w = std::get<std::vector<g::Word>>(words);
  if (w.size() != 1 || n > 255) return g::err::kInvalidStatement;
  const double val = w[0].value;
  if (val < 0) return g::err::kNegativeValue;
  if (n == 0 && val < 3) return 6;
  if (!g::is_setting(n)) return g::err::kInvalidStatement;
  if (n == 20 && val != 0 && setting(22) == 0) return g::err::kSoftLimitError;
  settings_[n] = g::is_integer_setting(n) ? std::floor(val) : val;
  if (n == 26) settings_[n] = static_cast<uint8_t>(static_cast<int>(val));
  if (n == 22 && val == 0) settings_[20] = 0;
  return 0;
}

}  // namespace rig::sim
