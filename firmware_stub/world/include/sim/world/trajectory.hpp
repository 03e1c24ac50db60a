#pragma once
// The stand carriage's path as piecewise constant-acceleration pieces in (x, z), appended by the
// GRBL planner as it executes blocks and cut short by feed holds, resets and limit trips. Any
// time in the retained history (and the planned future) can be evaluated, which the acoustic
// model's exact event solving needs. Units: m, s. Not thread-safe: owned by the I/O thread;
// snapshot() hands an immutable copy of a time window to other threads.

#include <deque>
#include <vector>

namespace rig::sim {

struct Axes2 {
  double x = 0, z = 0;
  Axes2 operator+(const Axes2& o) const { return {x + o.x, z + o.z}; }
  Axes2 operator*(double s) const { return {x * s, z * s}; }
};

struct Piece {
  double t0 = 0, t1 = 0;  ///< valid on [t0, t1)
  Axes2 p0, v0, a;        ///< state at t0 and constant acceleration
  Axes2 pos(double t) const {
    const double d = t - t0;
    return p0 + v0 * d + a * (0.5 * d * d);
  }
  Axes2 vel(double t) const { return v0 + a * (t - t0); }
};

struct KinematicState {
  Axes2 pos, vel, acc;
};

class Trajectory {
 public:
  explicit Trajectory(Axes2 start = {}) : rest_(start) {}

  /// State at t; before the first retained piece or after the last, at rest where it was/ends.
  KinematicState at(double t) const;
  /// Appends a piece starting where the path ends (at time max(end_time(), t0)).
  void append(double t0, double duration, Axes2 v0, Axes2 a);
  /// Drops every piece after t and stops there, keeping the position (hard stop: reset, limit).
  void stop_at(double t);
  /// Replaces everything after t by a deceleration at `decel` (m/s²) to rest. Returns the time
  /// at which it is at rest.
  double decelerate_from(double t, double decel);
  double end_time() const { return pieces_.empty() ? 0.0 : pieces_.back().t1; }
  Axes2 end_position() const;
  bool moving(double t) const { return !pieces_.empty() && t < pieces_.back().t1; }
  /// Forgets pieces that ended before t.
  void trim_before(double t);
  /// An independent copy holding only what [t0, t1] needs (for another thread).
  Trajectory snapshot(double t0, double t1) const;
  /// Teleport (position lost after a reset is not modelled; used by homing and tests).
  void set_position(double t, Axes2 p);

 private:
  std::deque<Piece> pieces_;
  Axes2 rest_;  // position before the first retained piece
};

}  // namespace rig::sim
