#include "sim/devices/grbl_device.hpp"

#include <algorithm>
#include <cmath>

namespace rig::sim {
namespace g = protocols::grbl;

namespace {

// Grbl 1.1h DEFAULTS_GENERIC ($$ order), grbl-notes.md §6.
const std::vector<std::pair<int, double>> kDefaults = {
    {0, 10},     {1, 25},    {2, 0},    {3, 0},    {4, 0},     {5, 0},     {6, 0},     {10, 1},    {11, 0.010},
    {12, 0.002}, {13, 0},    {20, 0},   {21, 0},   {22, 0},    {23, 0},    {24, 25},   {25, 500},  {26, 250},
    {27, 1},     {30, 1000}, {31, 0},   {32, 0},   {100, 250}, {101, 250}, {102, 250}, {110, 500}, {111, 500},
    {112, 500},  {120, 10},  {121, 10}, {122, 10}, {130, 200}, {131, 200}, {132, 200}};

const char* kUnlockMsg = "[MSG:'$H'|'$X' to unlock]\r\n";

}  // namespace

GrblDevice::GrblDevice(boost::asio::io_context& io, World& world, const SimTime& time, std::string link, GrblConfig cfg,
                       double baud)
    : io_(io),
      world_(world),
      time_(time),
      pty_(io, std::move(link), baud),
      timer_(io),
      dwell_timer_(io),
      critical_timer_(io),
      cfg_(std::move(cfg)) {
  settings_ = cfg_.settings;  // the stand's EEPROM, on top of the defaults for what it lacks
  for (const auto& [n, v] : kDefaults) settings_.emplace(n, v);
  world_.stand().set_position(now(), {(cfg_.boot_x_mm + travel(0) / 2) / 1000, (cfg_.boot_z_mm + travel(2)) / 1000});
  power_up(cfg_.eeprom_lost);
  pty_.start([this](std::string_view b) { on_bytes(b); });
}

// main(): settings_init() reports a bad EEPROM as error:7, restores the defaults and lists
// them, before the banner; Grbl believes it is at machine zero wherever the carriage is.
void GrblDevice::power_up(bool eeprom_lost) {
  const double t = now();
  world_.stand().stop_at(t);
  ++gen_;
  timer_.cancel();
  dwell_timer_.cancel();
  critical_timer_.cancel();
  queue_.clear();
  current_.reset();
  pending_.clear();
  intake_.reset();
  line_waiting_ok_ = status_deferred_ = critical_ = critical_loop_ = wait_full_ = false;
  on_drained_ = nullptr;
  std::string boot;
  if (eeprom_lost) {
    restore_defaults();
    boot += "error:" + std::to_string(g::err::kEepromReadFail) + "\r\n" + settings_listing();
  }
  const auto p = physical(t);
  offset_x_ = p[0];
  offset_z_ = p[1];
  state_ = setting(g::setting::kHoming) != 0 ? State::Alarm : State::Idle;
  boot += g::kBanner;
  if (state_ == State::Alarm) boot += kUnlockMsg;
  soft_reset_state();
  send(boot);
}

void GrblDevice::reboot(bool eeprom_lost) {
  power_up(eeprom_lost);
}

void GrblDevice::restore_defaults() {
  settings_.clear();
  for (const auto& [n, v] : kDefaults) settings_[n] = v;
}

std::string GrblDevice::settings_listing() const {
  std::string out;
  for (const auto& [n, val] : settings_) {
    const double shown = n == 26 ? static_cast<double>(static_cast<uint8_t>(val)) : val;
    out += "$" + std::to_string(n) + "=" + g::format_number(shown, g::setting_decimals(n)) + "\r\n";
  }
  return out;
}

double GrblDevice::setting(int n) const {
  auto it = settings_.find(n);
  return it == settings_.end() ? 0.0 : it->second;
}

std::array<double, 2> GrblDevice::physical(double t) const {
  const auto k = world_.stand().at(t);
  return {k.pos.x * 1000 - travel(0) / 2, k.pos.z * 1000 - travel(2)};
}

std::array<double, 3> GrblDevice::mpos() {
  const auto p = physical(now());
  return {p[0] - offset_x_, 0.0, p[1] - offset_z_};
}

std::string GrblDevice::state_name() const {
  switch (state_) {
    case State::Idle:
      return "Idle";
    case State::Run:
      return "Run";
    case State::Hold:
      return "Hold";
    case State::Jog:
      return "Jog";
    case State::Alarm:
      return "Alarm";
    case State::Home:
      return "Home";
    case State::Check:
      return "Check";
    case State::Sleep:
      return "Sleep";
  }
  return "?";
}

void GrblDevice::send(std::string s) {
  pty_.write(std::move(s));
}

bool GrblDevice::limit_active(int axis, double p) const {
  if (pin_fault_.find(axis == 0 ? 'X' : 'Z') != std::string::npos) return true;
  return p > 0.0 || p < -(travel(axis) + 1.0);  // home switch at 0, far switch 1 mm past the travel
}

void GrblDevice::on_bytes(std::string_view b) {
  std::vector<g::LineIntake::Item> items;
  intake_.feed(b, items);
  for (auto& it : items) {
    if (auto* r = std::get_if<g::LineIntake::Realtime>(&it)) {
      realtime(r->byte);
    } else if (!critical_) {
      pending_.push_back(std::move(it));  // lines wait while the main loop is blocked
    }
  }
  process();
}

void GrblDevice::process() {
  while (!pending_.empty() && !critical_ && !line_waiting_ok_ && state_ != State::Home &&
         !(state_ == State::Hold && hold_sub_ == 0) && state_ != State::Sleep) {
    auto item = std::move(pending_.front());
    pending_.pop_front();
    execute(std::get<g::LineIntake::Line>(item));
  }
}

void GrblDevice::realtime(uint8_t b) {
  // Real Grbl clears a pending reset as it enters its critical-event loop: one that arrives
  // between ALARM:1/2 and "[MSG:Reset to continue]" is lost.
  if (b == g::rt::kReset) return critical_ && !critical_loop_ ? void() : soft_reset();
  if (critical_) return;  // critical alarm: only a reset is served
  switch (b) {
    case g::rt::kStatus:
      if (state_ == State::Home) {
        status_deferred_ = true;
      } else {
        status_report();
      }
      return;
    case g::rt::kFeedHold:
      return feed_hold();
    case g::rt::kCycleStart:
      return resume();
    case g::rt::kJogCancel:
      if (state_ == State::Jog) feed_hold();
      return;
    default:
      return;  // overrides, door: accepted and ignored
  }
}

void GrblDevice::status_report() {
  const double t = now();
  const auto p = physical(t);
  g::Status s;
  s.state = state_name();
  if (state_ == State::Hold) s.substate = hold_sub_;
  s.pos = {p[0] - offset_x_, 0.0, p[1] - offset_z_};
  s.machine = (static_cast<int>(setting(10)) & 1) != 0;
  if (static_cast<int>(setting(10)) & 2) {
    s.buffer = std::make_pair(g::kPlannerBlocks - static_cast<int>(queue_.size()) - (current_ ? 1 : 0), g::kRxBuffer);
  }
  const bool busy = state_ == State::Run || state_ == State::Jog || state_ == State::Hold || state_ == State::Home;
  if (busy) {
    const auto v = world_.stand().at(t).vel;
    s.feed = std::hypot(v.x, cfg_.has_z ? v.z : 0.0) * 1000 * 60;
  }
  if (limit_active(0, p[0])) s.pins += "X";
  if (limit_active(2, p[1])) s.pins += "Z";
  s.inches = setting(13) != 0;
  // report_realtime_status: WCO every 10 (idle) / 30 (busy) reports, Ov every 10 / 20; a WCO
  // report pushes Ov to the next one.
  if (wco_counter_ > 0) {
    --wco_counter_;
  } else {
    s.wco = std::array<double, 3>{0, 0, 0};
    wco_counter_ = busy ? 29 : 9;
    if (ov_counter_ == 0) ov_counter_ = 1;
  }
  if (ov_counter_ > 0) {
    --ov_counter_;
  } else {
    s.overrides = std::array<int, 3>{100, 100, 100};
    ov_counter_ = busy ? 19 : 9;
  }
  send(g::format_status(s) + "\r\n");
}

void GrblDevice::soft_reset() {
  const double t = now();
  std::string out;
  const bool moving = state_ == State::Run || state_ == State::Jog || state_ == State::Home ||
                      (state_ == State::Hold && hold_sub_ == 1);
  State next = State::Idle;
  if (critical_) {
    next = State::Alarm;
  } else if (moving) {
    world_.stand().stop_at(t);  // steppers killed: position may be lost (we keep it exact)
    out +=
        "ALARM:" + std::to_string(state_ == State::Home ? g::alarm::kHomingFailReset : g::alarm::kAbortCycle) + "\r\n";
    next = State::Alarm;
  } else if (state_ == State::Alarm || state_ == State::Sleep) {
    next = State::Alarm;
  } else if (state_ == State::Hold) {
    world_.stand().stop_at(t);
  }
  if (line_waiting_ok_) out += "ok\r\n";
  ++gen_;
  timer_.cancel();
  queue_.clear();
  current_.reset();
  pending_.clear();
  intake_.reset();
  line_waiting_ok_ = status_deferred_ = critical_ = wait_full_ = false;
  on_drained_ = nullptr;
  dwell_timer_.cancel();
  soft_reset_state();
  const auto p = physical(t);
  out += g::kBanner;
  if (next == State::Alarm && setting(21) != 0 && (limit_active(0, p[0]) || limit_active(2, p[1])))
    out += "[MSG:Check Limits]\r\n";
  if (next == State::Alarm) out += kUnlockMsg;
  state_ = next;
  send(out);
}

// What main()'s reset loop re-initialises: overrides and report counters, the parser's modal
// state, and the parser position synced to the machine position.
void GrblDevice::soft_reset_state() {
  hold_sub_ = 0;
  wco_counter_ = ov_counter_ = 0;
  absolute_ = true;
  inches_ = false;
  rapid_ = true;
  feed_ = 0;
  const auto p = physical(now());
  px_ = p[0] - offset_x_;
  pz_ = p[1] - offset_z_;
}

void GrblDevice::critical_alarm(int code) {
  const double t = now();
  if (code == g::alarm::kSoftLimit && (state_ == State::Run || state_ == State::Jog)) {
    world_.stand().decelerate_from(t, setting(120) * 1e-3);  // mm/s² → m/s²
  } else {
    world_.stand().stop_at(t);
  }
  ++gen_;
  timer_.cancel();
  queue_.clear();
  current_.reset();
  pending_.clear();
  critical_ = true;
  critical_loop_ = false;
  state_ = State::Alarm;
  send("ALARM:" + std::to_string(code) + "\r\n");
  // Grbl 1.1h on grbl-sim prints the critical-event message about 0.5 s after the alarm.
  critical_timer_.expires_after(std::chrono::milliseconds(kCriticalMessageDelayMs));
  critical_timer_.async_wait([this](boost::system::error_code ec) {
    if (ec || !critical_) return;
    critical_loop_ = true;
    send("[MSG:" + std::string(g::kResetToContinue) + "]\r\n");
  });
}

void GrblDevice::trip_limit(char axis) {
  pin_fault_ += axis;
  if (setting(21) != 0 && state_ != State::Alarm) critical_alarm(g::alarm::kHardLimit);
}

void GrblDevice::inject_garbage(std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += static_cast<char>(0x20 + garbage_rng_.next() % 0x5f);
  send(s + "\r\n");
}

void GrblDevice::execute(const g::LineIntake::Line& l) {
  if (l.overflow) return error(g::err::kOverflow);
  if (l.text.empty()) return ok();
  if (l.text[0] == '$') {
    const int e = system_command(l.text);
    if (e > 0) error(e);
    if (e == 0) ok();
    return;
  }
  if (state_ == State::Alarm || state_ == State::Jog) return error(g::err::kSystemGcLock);
  const int e = gcode(l.text, false);
  if (e > 0) error(e);
  if (e == 0) ok();  // < 0: the ok comes later (or was already sent)
}

double GrblDevice::move_duration(double dx, double dz, double feed) const {
  const double len = std::hypot(dx, dz);
  if (len <= 0) return 0;
  const double ux = std::abs(dx) / len, uz = std::abs(dz) / len;
  double v = feed > 0 ? feed / 60 : 1e30;
  double a = 1e30;
  if (ux > 0) v = std::min(v, setting(110) / 60 / ux), a = std::min(a, setting(120) / ux);
  if (uz > 0) v = std::min(v, setting(112) / 60 / uz), a = std::min(a, setting(122) / uz);
  v = std::min(v, std::sqrt(len * a));
  return 2 * v / a + (len - v * v / a) / v;
}

void GrblDevice::plan_move(double t0, double fx, double fz, double tx, double tz, double feed) {
  const double dx = tx - fx, dz = tz - fz, len = std::hypot(dx, dz);
  if (len <= 0) return;
  const double ux = dx / len, uz = dz / len;
  double v = feed > 0 ? feed / 60 : 1e30;
  double a = 1e30;
  if (ux != 0) v = std::min(v, setting(110) / 60 / std::abs(ux)), a = std::min(a, setting(120) / std::abs(ux));
  if (uz != 0) v = std::min(v, setting(112) / 60 / std::abs(uz)), a = std::min(a, setting(122) / std::abs(uz));
  v = std::min(v, std::sqrt(len * a));
  const double ta = v / a, tc = (len - v * ta) / v;
  const Axes2 u{ux / 1000, uz / 1000};  // mm → m in the world's trajectory
  auto& tr = world_.stand();
  tr.append(t0, ta, {}, u * a);
  if (tc > 1e-9) tr.append(t0, tc, u * v, {});
  tr.append(t0, ta, u * v, u * -a);
}

void GrblDevice::start_next_block() {
  if (current_ || queue_.empty()) return;
  current_ = queue_.front();
  queue_.pop_front();
  const double t = std::max(now(), world_.stand().end_time());
  const auto p = physical(t);
  const double tx = current_->x + offset_x_, tz = current_->z + offset_z_;
  const double feed = current_->feed > 0 ? current_->feed : 1e9;
  plan_move(t, p[0], p[1], tx, tz, feed);
  current_end_ = world_.stand().end_time();
  // A move past a switch trips it on the way (hard limits) at the moment it gets there.
  double t_trip = -1;
  for (double s = t; s <= current_end_; s += 1e-3) {
    const auto q = physical(s);
    if ((q[0] > 0 || q[0] < -(travel(0) + 1.0)) || (cfg_.has_z && (q[1] > 0 || q[1] < -(travel(2) + 1.0)))) {
      t_trip = s;
      break;
    }
  }
  const uint64_t gen = ++gen_;
  if (t_trip >= 0 && setting(21) != 0) {
    timer_.expires_at(time_.at(t_trip));
    timer_.async_wait([this, gen](boost::system::error_code ec) {
      if (!ec && gen == gen_) critical_alarm(g::alarm::kHardLimit);
    });
    return;
  }
  timer_.expires_at(time_.at(current_end_));
  timer_.async_wait([this, gen](boost::system::error_code ec) {
    if (!ec) block_done(gen);
  });
}

void GrblDevice::block_done(uint64_t gen) {
  if (gen != gen_) return;
  current_.reset();
  if (!queue_.empty()) {
    start_next_block();
  } else if (state_ == State::Run || state_ == State::Jog) {
    state_ = State::Idle;
  }
  // A motion line held for a free planner block, or a dwell/sync waiting for the drain.
  if (wait_full_ && queue_.size() + (current_ ? 1 : 0) < static_cast<std::size_t>(g::kPlannerBlocks)) {
    wait_full_ = false;
    line_waiting_ok_ = false;
    ok();
  }
  if (on_drained_ && !current_ && queue_.empty()) std::exchange(on_drained_, nullptr)();
  process();
}

void GrblDevice::feed_hold() {
  const double t = now();
  if (state_ == State::Idle) {
    state_ = State::Hold;
    hold_sub_ = 0;
    return;
  }
  if (state_ != State::Run && state_ != State::Jog) return;
  const bool jog = state_ == State::Jog;
  const double t_stop =
      world_.stand().decelerate_from(t, 1e-3 * std::min(setting(120), cfg_.has_z ? setting(122) : 1e30));  // m/s²
  ++gen_;
  timer_.cancel();
  if (jog) {
    queue_.clear();
    current_.reset();
  } else {
    state_ = State::Hold;
    hold_sub_ = 1;
  }
  const uint64_t gen = gen_;
  timer_.expires_at(time_.at(t_stop));
  timer_.async_wait([this, gen, jog](boost::system::error_code ec) {
    if (ec || gen != gen_) return;
    if (jog) {
      // Jog cancelled: parser synced to where the carriage stopped.
      const auto p = physical(now());
      px_ = p[0] - offset_x_;
      pz_ = p[1] - offset_z_;
      state_ = State::Idle;
    } else {
      hold_sub_ = 0;
    }
    process();
  });
}

void GrblDevice::resume() {
  if (state_ != State::Hold || hold_sub_ != 0) return;  // ~ during Hold:1 is dropped
  if (current_) {
    queue_.push_front(*current_);
    current_.reset();
  }
  if (queue_.empty()) {
    state_ = State::Idle;
  } else {
    state_ = State::Run;
    start_next_block();
  }
  process();
}

void GrblDevice::home() {
  state_ = State::Home;
  double t = now();
  auto p = physical(t);
  const double seek = setting(25), locate = setting(24), pull = setting(27);
  std::vector<int> axes;
  if (cfg_.has_z) axes.push_back(2);
  axes.push_back(0);
  bool fail = false;
  for (int ax : axes) {
    const std::size_t i = ax == 0 ? 0 : 1;
    const double start = p[i];
    const double search = 1.5 * travel(ax);
    auto leg = [&](double from, double to, double feed) {
      const double fx = i == 0 ? from : p[0], fz = i == 1 ? from : p[1];
      const double tx = i == 0 ? to : p[0], tz = i == 1 ? to : p[1];
      plan_move(t, fx, fz, tx, tz, feed);
      t = world_.stand().end_time();
    };
    if (homing_fails_ || start + search < 0) {
      leg(start, start + search, seek);  // the switch never closes
      fail = true;
      break;
    }
    leg(start, 0, seek);
    leg(0, -pull, seek);
    leg(-pull, 0, locate);
    leg(0, -pull, locate);
    p[i] = -pull;
    (ax == 0 ? offset_x_ : offset_z_) = 0;  // MPos = −pull-off at the pull-off point
  }
  homing_fails_ = false;
  const uint64_t gen = ++gen_;
  line_waiting_ok_ = true;
  timer_.expires_at(time_.at(t));
  timer_.async_wait([this, gen, fail](boost::system::error_code ec) {
    if (ec || gen != gen_) return;
    line_waiting_ok_ = false;
    if (status_deferred_) {
      status_deferred_ = false;
      status_report();
    }
    if (fail) {
      state_ = State::Alarm;
      send("ALARM:" + std::to_string(g::alarm::kHomingFailApproach) + "\r\nok\r\n" + std::string(g::kBanner) +
           kUnlockMsg);
    } else {
      const auto q = physical(now());
      px_ = q[0] - offset_x_;
      pz_ = q[1] - offset_z_;
      state_ = State::Idle;
      ok();
    }
    process();
  });
}

}  // namespace rig::sim
