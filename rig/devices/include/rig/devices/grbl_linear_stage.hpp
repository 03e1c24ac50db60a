#pragma once
// The linear stand's driver: Grbl 1.1 (protocols/grbl.hpp, protocols/docs/grbl-notes.md) over a
// byte stream (a serial port by default; tests script one). X runs along the rail, Z (optional)
// sets the height. Positions are machine millimetres as the controller reports them (the bench
// file maps them onto the rail), feeds mm/min, times seconds.
//
// Send-and-wait, one line in flight (request_queue.hpp), each with a timeout; real-time bytes
// (feed hold, reset, the 5 Hz status poll) go out at once. connect() sends a soft reset and
// synchronises on the banner (never trusts an open-time banner). A move is "G90 G1 …" followed by
// a "G4 P0.01" barrier whose ok means the motion has ended; its timeout follows from the
// distance and the controller's own $110/$120 (motion_timeout_s).
//
// Settings: after every banner (connect, reset, settle) the driver reads `$$` before anything
// else goes out and compares it with cfg.expected (the bench's): a difference faults the stand
// and refuses homing and motion, the reason naming each setting (and an error:7 at boot, when the
// controller lost its EEPROM), until a reset finds them right; with cfg.write_settings the
// driver writes the expected values first and reads them back.
//
// Feed hold: Grbl stops but keeps the queued lines (a later '~' would run them). The driver
// settles it: waits for Hold:0 (at most the deceleration time plus a second), soft-resets (no
// alarm from Hold:0, machine position kept), reads the settings, and only then sends what was
// requested meanwhile; health says "settling" until then. A reset while still moving gives
// ALARM:3 (Inactive: home again).
//
// Every operation completes exactly once, on the I/O thread, with a Status: InvalidArgument
// (refused before anything was sent, e.g. beyond the soft limits, or not homed), Rejected (error:N
// with Grbl's reason, or an alarm), Timeout, Disconnected (port gone, or the controller reset by
// itself), Cancelled (feed hold, reset, close). Alarms fault the device and fail everything
// pending. Lifecycle: connect() → Inactive (state readable); home()/unlock() → Active (motion
// allowed). Threading: I/O thread only; no call blocks.

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/grbl.hpp"
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"
#include "rig/devices/request_queue.hpp"
#include "rig/transport/byte_stream.hpp"

namespace rig::devices {

struct StageState {
  std::string state;  ///< Idle, Run, Hold, Jog, Alarm, Home, Check, Door, Sleep, or "" before the first report
  int substate = -1;
  double x_mm = 0, z_mm = 0;
  double feed_mm_min = 0;
  std::string pins;    ///< limit switches seen closed
  double stamp_s = 0;  ///< host time of the report (rig::steady_now_s)
};

struct StageLimits {
  double x_min_mm = -800, x_max_mm = 0;
  double z_min_mm = -400, z_max_mm = 0;
  double max_feed_mm_min = 90000;
};

struct GrblConfig {
  std::string path;
  unsigned baud = 115200;
  bool has_z = false;
  StageLimits limits;
  protocols::grbl::Settings expected;  ///< what `$$` must show; empty: read, not checked
  bool write_settings = false;         ///< write differing expected settings, then check again
  double command_timeout_s = 2.0;
  double homing_timeout_s = 60.0;
  double poll_period_s = 0.2;
};

class GrblLinearStage {
 public:
  /// How long a reset after ALARM:1/2 waits for "[MSG:Reset to continue]" (real Grbl 1.1h prints
  /// it about 0.5 s after the alarm, measured on grbl-sim).
  static constexpr double kCriticalMessageWaitS = 1.5;
  using Done = std::function<void(Status)>;

  /// Over a serial port at cfg.path.
  GrblLinearStage(boost::asio::io_context& io, GrblConfig cfg);
  /// Over any byte stream (opened at cfg.path, cfg.baud on connect).
  GrblLinearStage(boost::asio::io_context& io, GrblConfig cfg, std::unique_ptr<transport::ByteStream> link);
  ~GrblLinearStage();

  void connect(Done done);
  void home(Done done);
  void unlock(Done done);
  /// Moves to (x, z) at `feed`; completes when the motion has ended (not when it was planned).
  void move_to(double x_mm, std::optional<double> z_mm, double feed_mm_min, Done done);
  /// How long the motion-done barrier of a move from here to (x, z) at `feed` may take [s]: the
  /// trapezoid at min(feed, $11x) and $12x from the last `$$`, ×1.25 + 2 s.
  double motion_timeout_s(double x_mm, std::optional<double> z_mm, double feed_mm_min) const;
  /// Feed hold now (real-time byte): motion decelerates and stops; pending moves fail Cancelled;
  /// then the controller is settled (above) before anything else is sent.
  void feed_hold();
  /// Soft reset: stops at once (the controller may report ALARM:3); pending operations fail.
  void reset(Done done);
  void close();
  /// A raw line (technician console, tests): its ok or error:N.
  void command(std::string line, Done done, double timeout_s = 0);

  StageState state() const { return state_; }
  Lifecycle lifecycle() const { return lifecycle_; }
  /// Degraded for 5 s after a garbled line (a corrupted reply may have been an "ok"), with the
  /// line; faults and timeouts as they happened.
  Health health() const;
  /// Called on the I/O thread each time the stand faults (an alarm, a lost port, a reset by
  /// itself, settings that differ), with the reason. A fault while no request is in flight (the
  /// sweep waiting for the motors to settle) reaches the caller only this way.
  void on_fault(std::function<void(const std::string& reason)> f) { on_fault_ = std::move(f); }
  uint64_t garbled_lines() const { return garbled_; }
  /// A command timed out, an alarm or a reset happened: replies may be lost or misread, so
  /// resynchronise (soft reset, home) before moving again. Garbled lines alone don't.
  /// Not while settling after a feed hold: that is a resynchronisation already.
  bool needs_resync() const { return health_.level != HealthLevel::kOk && !settling_ && !settle_resetting_; }
  /// Grbl's version from its last banner ("1.1h"; empty before the first).
  const std::string& banner_version() const { return banner_version_; }
  /// The last value of a bracketed feedback line ("VER" after `$I`: "1.1h.20190830:"), if seen.
  std::optional<std::string> feedback(const std::string& tag) const {
    auto it = feedback_.find(tag);
    return it == feedback_.end() ? std::nullopt : std::optional<std::string>(it->second);
  }
  /// The settings of the last `$$` (empty before the first).
  const protocols::grbl::Settings& settings() const { return settings_; }
  const StageLimits& limits() const { return cfg_.limits; }
  bool supports_z() const { return cfg_.has_z; }

 private:
  using Requests = RequestQueue<rig::Done>;
  void on_data(std::string_view b);
  void on_line(std::string_view line);
  Error timed_out(const Requests::Request& r);
  /// Sends a soft reset; `on_banner` gets Grbl's banner, or a Timeout after 3 s. After a critical
  /// alarm the reset waits for "[MSG:Reset to continue]" (at most kCriticalMessageWaitS): Grbl
  /// discards a reset that arrives before it enters its critical-event loop.
  void soft_reset(Done on_ready, std::string timeout_reason);
  void send_reset(std::string timeout_reason);
  void banner_done(Status s);
  // grbl_stage_resync.cpp: the settings check and the settle after a feed hold.
  void read_settings(Done done, bool may_write);
  void settings_read(Done done, bool may_write);
  void write_settings(std::vector<protocols::grbl::SettingMismatch> todo, Done done);
  Status settings_verdict();
  void on_status_for_settle(const protocols::grbl::Status& s);
  void settle();
  Status motion_refused() const;
  void poll();
  void fault(std::string reason);

  boost::asio::io_context& io_;
  GrblConfig cfg_;
  std::unique_ptr<transport::ByteStream> link_;
  Requests requests_;
  boost::asio::steady_timer poll_timer_, sync_timer_;
  std::string rx_;
  Done on_banner_;  // a reset we asked for
  StageState state_;
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  Health health_;
  std::function<void(const std::string&)> on_fault_;
  uint64_t garbled_ = 0;
  protocols::grbl::Settings settings_, reading_;  ///< the last `$$`; one being read
  std::string banner_version_;
  std::map<std::string, std::string> feedback_;
  bool reading_settings_ = false;
  std::string settings_fault_;     ///< the settings differ: motion refused, this is why
  bool eeprom_lost_ = false;       ///< error:7 outside any request: the controller restored its defaults
  bool settling_ = false;          ///< after a feed hold: waiting for Hold:0, then a reset
  bool settle_resetting_ = false;  ///< the settle's reset and `$$` are under way
  std::vector<Done> joined_;       ///< resets asked for while one was under way
  uint64_t polls_sent_ = 0, reports_seen_ = 0, reports_before_hold_ = 0;
  boost::asio::steady_timer settle_timer_;
  bool synced_ = false;         ///< a banner was seen since the port was opened
  bool critical_ = false;       ///< ALARM:1/2 seen, "[MSG:Reset to continue]" not yet
  std::string deferred_reset_;  ///< a reset waiting for that message: its timeout reason
  double last_garbled_s_ = -1e9;
  std::string last_garbled_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::devices
