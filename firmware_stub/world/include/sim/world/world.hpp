#pragma once
// The simulator's one world (docs/architecture.md §3): the stand carriage (x, optional z), the drone
// on it (height, lift and jitter driven by motor thrust), the surface under the sensors, the air,
// and one clock per device. Owned and advanced by the I/O thread; snapshot() gives other threads
// (IQ synthesis) an immutable Motion for a time window. Units: m, s, rad, °C. Deterministic for
// a seed, given the same sequence of calls.

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "sim/acoustics/iq_model.hpp"
#include "sim/acoustics/rng.hpp"
#include "sim/acoustics/scenario.hpp"
#include "sim/world/trajectory.hpp"

namespace rig::sim {

/// A device's own clock: local = offset + (1 + drift)·t + jitter (jitter per reading).
struct DeviceClockParams {
  double offset_s = 0, drift_ppm = 0, jitter_s = 0;
};
class DeviceClock {
 public:
  DeviceClock() = default;
  DeviceClock(DeviceClockParams p, uint64_t seed) : p_(p), rng_(seed) {}
  double local(double t) { return p_.offset_s + (1 + p_.drift_ppm * 1e-6) * t + p_.jitter_s * rng_.normal(); }
  double local_exact(double t) const { return p_.offset_s + (1 + p_.drift_ppm * 1e-6) * t; }
  const DeviceClockParams& params() const { return p_; }

 private:
  DeviceClockParams p_;
  Rng rng_;
};

/// Surface under the sensors along x: [x0, x1) → surface name; elsewhere the default.
struct SurfaceSpan {
  double x0 = 0, x1 = 0;
  std::string surface;
};

struct WorldConfig {
  double height_m = 0.56;         ///< sensor height with z = 0 and motors off
  bool has_z = false;             ///< the Z axis moves the drone up (height = height_m + z)
  std::string surface = "table";  ///< default surface
  std::vector<SurfaceSpan> layout;
  std::string surfaces_dir;  ///< where <name>.json live
  AirState air;
  AcousticParams acoustics;
  AirflowParams airflow;
  PlatformParams platform;
  double lift_tau_s = 0.3;                          ///< lift follows thrust with this time constant
  std::map<std::string, DeviceClockParams> clocks;  ///< "stand", "evalkit", "crazyflie", "natnet"
};
/// Parses the "world" object of the simulator config; errors name origin and field.
WorldConfig world_config_from_json(const nlohmann::json& j, const std::string& origin, const std::string& base_dir);

/// What really happened at t (for the control channel's "truth" and for tests).
struct Truth {
  double t = 0;
  BodyState body;
  double sensor_height_m = 0;
  double thrust = 0;
  std::string surface;
  double temperature_c = 20, humidity_pct = 50;
};

class World {
 public:
  World(WorldConfig cfg, uint64_t seed);

  const WorldConfig& config() const { return cfg_; }
  Trajectory& stand() { return stand_; }
  const Trajectory& stand() const { return stand_; }

  void set_thrust(double t_now, double thrust);  ///< 0..1, from the Crazyflie's motors
  double thrust() const { return thrust_; }
  /// Sim time [s] the motors last stopped (thrust from above 0 to 0); -1 if they never ran. The
  /// soak measures rigd's reaction with it, whatever delays the one who asks.
  double motors_stopped_t() const { return stopped_t_; }
  void set_default_surface(const std::string& name);  ///< a technician swapping the floor
  /// Loads (and caches) a surface by name; throws std::runtime_error if unknown.
  const Surface& surface(const std::string& name);
  std::string surface_at(double x) const;
  void set_air(AirState a) { cfg_.air = a; }
  /// A manual height change (no Z axis): the technician moves the stand.
  void set_base_height(double h) { cfg_.height_m = h; }
  const AirState& air() const { return cfg_.air; }
  PulseConditions conditions() const { return cfg_.airflow.conditions(thrust_, cfg_.air); }
  DeviceClock& clock(const std::string& device);

  /// Drone body state at t (advances the jitter processes to t; t must not go backwards by
  /// more than the retained 10 s).
  BodyState body(double t);
  Truth truth(double t);
  /// An immutable Motion valid on [t0, t1], safe to use from another thread.
  std::shared_ptr<const Motion> snapshot(double t0, double t1);
  std::vector<SensorSpec> sensors() const;

 private:
  struct Jitter {
    double x = 0, v = 0, t = 0;
    double gain = 0;                                // noise drive, ∝ thrust
    std::deque<std::pair<double, double>> samples;  // (value, rate) every 1 ms from t_first
    double t_first = 0;
  };
  void advance_jitter(Jitter& j, double t, double f0, double rate_rms_at_hover, Rng& rng);
  double lift(double t) const;

  WorldConfig cfg_;
  Trajectory stand_;
  double thrust_ = 0, thrust_t_ = 0, lift_at_change_ = 0, stopped_t_ = -1;
  std::string default_surface_;
  std::map<std::string, Surface> surfaces_;
  std::map<std::string, DeviceClock> clocks_;
  Jitter pitch_, vertical_;
  Rng rng_pitch_, rng_vert_;
  uint64_t seed_;
};

}  // namespace rig::sim
