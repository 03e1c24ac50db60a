#pragma once
// Simulated linear stand: Grbl 1.1h (protocols/docs/grbl-notes.md) on a pseudo-terminal at
// 115200 baud, driving the world's carriage (X) and optionally its height (Z).
//
// Reproduced: line intake and real-time bytes; exactly one ok/error:N per line; G0/G1/G4/G20/G21/
// G53/G90/G91 (+ G17/G54/G94, M2/M30/M3/M5/M8/M9 as no-ops) with Grbl's error codes; $$, $N=v,
// $I, $G, $#, $X, $H, $C, $J=; status reports with WCO/Ov counters and Pn; feed hold, resume,
// jog cancel, soft reset with ALARM:3, soft-limit ALARM:2 and hard-limit ALARM:1 as critical
// alarms that block until reset, homing (seek, pull-off, locate) with ALARM:8/9; boot into Alarm
// when homing is enabled; a 15-block planner whose full queue delays the ok; trapezoidal
// moves from $11x/$12x (each block starts and ends at rest: no junction blending).
// Not simulated: arcs (G2/G3 reply error:20), probing, coordinate-system offsets, overrides.
//
// Coordinates: Grbl machine space is negative (0 at the home switch, −$13x at the far end). The
// physical carriage position p [mm] has the switch at 0; MPos = p − offset, and offset is set by
// homing (at boot Grbl believes it is at 0). World x [m] = (p + $130/2)/1000 (rail centre = 0);
// world z [m] = (p_z + $132)/1000 (bottom of travel = the base height).
// Threading: I/O thread.

#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/grbl.hpp"
#include "sim/devices/evalkit_device.hpp"
#include "sim/runtime/pty_endpoint.hpp"
#include "sim/world/world.hpp"

namespace rig::sim {

struct GrblConfig {
  std::map<int, double> settings;  ///< the EEPROM's values where they differ from Grbl's defaults ($n → value)
  bool eeprom_lost = false;        ///< power up with a bad EEPROM: error:7, defaults restored
  double boot_x_mm = -300;         ///< physical carriage position at power-up (switch at 0)
  double boot_z_mm = -100;
  bool has_z = false;
};

class GrblDevice {
 public:
  /// ALARM:1/2 → "[MSG:Reset to continue]" (measured on Grbl 1.1h in grbl-sim); a reset before it is lost.
  static constexpr int kCriticalMessageDelayMs = 500;
  GrblDevice(boost::asio::io_context& io, World& world, const SimTime& time, std::string link, GrblConfig cfg,
             double baud = 115200);

  PtyEndpoint& endpoint() { return pty_; }
  /// Fault: a limit switch closes (axis 'X' or 'Z'); with $21=1 that is ALARM:1.
  void trip_limit(char axis);
  /// Releases switches stuck by trip_limit (the technician freed the carriage or the wiring).
  void clear_limits() { pin_fault_.clear(); }
  /// Fault: the next homing cycle does not find its switch (ALARM:9).
  void fail_next_homing() { homing_fails_ = true; }
  /// Fault: the controller power-cycles (brown-out, USB re-enumeration); with `eeprom_lost` its
  /// EEPROM reads bad, so it reports error:7 and boots on the defaults.
  void reboot(bool eeprom_lost);
  /// Fault: garbage bytes on the line.
  void inject_garbage(std::size_t n);
  /// Machine position now [mm] (for tests through the control channel).
  std::array<double, 3> mpos();
  std::string state_name() const;

 private:
  enum class State { Idle, Run, Hold, Jog, Alarm, Home, Check, Sleep };
  struct Block {
    double x = 0, z = 0;  // target, machine mm
    double feed = 0;      // mm/min; 0 = rapid
    bool jog = false;
  };

  void on_bytes(std::string_view b);
  void process();
  void realtime(uint8_t b);
  void execute(const protocols::grbl::LineIntake::Line& l);
  int gcode(const std::string& line, bool jog);  // returns error code or 0; may defer the ok
  int system_command(const std::string& line);
  void send(std::string s);
  void ok() { send("ok\r\n"); }
  void error(int code) { send("error:" + std::to_string(code) + "\r\n"); }
  void status_report();
  void soft_reset();
  void soft_reset_state();
  void power_up(bool eeprom_lost);
  std::string settings_listing() const;
  void critical_alarm(int code);
  void start_next_block();
  void block_done(uint64_t gen);
  void feed_hold();
  void resume();
  void home();
  double setting(int n) const;
  void restore_defaults();
  double travel(int axis) const { return setting(130 + axis); }
  double now() const { return time_.now(); }
  std::array<double, 2> physical(double t) const;  // p_x, p_z in mm
  void plan_move(double t0, double from_x, double from_z, double to_x, double to_z, double feed_mm_min);
  double move_duration(double dx, double dz, double feed) const;
  bool limit_active(int axis, double p) const;

  boost::asio::io_context& io_;
  World& world_;
  const SimTime& time_;
  PtyEndpoint pty_;
  boost::asio::steady_timer timer_, dwell_timer_, critical_timer_;
  GrblConfig cfg_;
  std::map<int, double> settings_;
  protocols::grbl::LineIntake intake_;
  std::deque<protocols::grbl::LineIntake::Item> pending_;

  State state_ = State::Idle;
  int hold_sub_ = 0;
  bool critical_ = false;             // ALARM:1/2: nothing but 0x18 is served
  bool critical_loop_ = false;        // "[MSG:Reset to continue]" printed: a reset is now taken
  bool line_waiting_ok_ = false;      // a line's ok is held (planner full, dwell, sync)
  bool wait_full_ = false;            // ... because the planner was full
  std::function<void()> on_drained_;  // runs when the planner has emptied (G4)
  bool status_deferred_ = false;      // '?' during homing: answered at the end
  int wco_counter_ = 0, ov_counter_ = 0;
  double offset_x_ = 0, offset_z_ = 0;  // MPos = p − offset
  std::deque<Block> queue_;
  std::optional<Block> current_;
  double current_end_ = 0;
  uint64_t gen_ = 0;
  // Parser modal state.
  bool absolute_ = true, inches_ = false, rapid_ = true;
  double feed_ = 0;         // mm/min, 0 = undefined
  double px_ = 0, pz_ = 0;  // parser position (machine mm)
  bool homing_fails_ = false;
  std::string pin_fault_;  // axes whose switch is forced closed
  Rng garbage_rng_{77};
};

}  // namespace rig::sim
