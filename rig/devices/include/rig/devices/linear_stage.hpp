#pragma once
// Role interface of the linear stand (X along the rail, optional Z for height), whatever drives
// it. Positions are machine millimetres as the controller reports them; the bench file maps them
// onto the rail. Every operation completes exactly once, on the I/O thread, with a Status:
// InvalidArgument (refused before anything was sent, e.g. beyond the soft limits), Rejected
// (the controller refused: error:N or an alarm), Timeout, Disconnected, Cancelled.
// Lifecycle: connect() → Inactive (state readable); home()/unlock() → Active (motion allowed).
// Threading: I/O thread only; no call blocks.

#include <functional>
#include <optional>
#include <string>

#include "rig/core/health.hpp"
#include "rig/core/result.hpp"

namespace rig::devices {

struct StageState {
  std::string state;  ///< Idle, Run, Hold, Jog, Alarm, Home, Check, Door, Sleep, or "" before the first report
  int substate = -1;
  double x_mm = 0, z_mm = 0;
  double feed_mm_min = 0;
  std::string pins;    ///< limit switches seen closed
  double stamp_s = 0;  ///< host time of the report (steady clock seconds)
};

struct StageLimits {
  double x_min_mm = -800, x_max_mm = 0;
  double z_min_mm = -400, z_max_mm = 0;
  double max_feed_mm_min = 90000;
};

class LinearStage {
 public:
  using Done = std::function<void(Status)>;
  virtual ~LinearStage() = default;

  virtual void connect(Done done) = 0;
  virtual void home(Done done) = 0;
  virtual void unlock(Done done) = 0;
  /// Moves to (x, z) at `feed`; completes when the motion has ended (not when it was planned).
  virtual void move_to(double x_mm, std::optional<double> z_mm, double feed_mm_min, Done done) = 0;
  /// Feed hold now (real-time byte): motion decelerates and stops; pending moves fail Cancelled.
  virtual void feed_hold() = 0;
  /// Soft reset: stops at once (the controller may report ALARM:3); pending operations fail.
  virtual void reset(Done done) = 0;
  virtual void close() = 0;

  virtual StageState state() const = 0;
  virtual Lifecycle lifecycle() const = 0;
  virtual Health health() const = 0;
  virtual const StageLimits& limits() const = 0;
  virtual bool supports_z() const = 0;
};

}  // namespace rig::devices
