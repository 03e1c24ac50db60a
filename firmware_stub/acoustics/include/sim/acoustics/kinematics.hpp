#pragma once
// Rigid-body kinematics of the drone and exact acoustic event solving (docs/physics.md §2.3).
// Frame: x along the baseline (A → B), y across, z up; the floor is z = 0. Units: m, s, rad.
// Pitch θ rotates the body about +y; the sensors sit at body offsets from the centre of mass.
// Pure functions plus a read-only Motion interface: safe from any thread if the Motion is.

#include <cmath>

namespace rig::sim {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  double norm() const { return std::sqrt(x * x + y * y + z * z); }
};

/// State of the drone's centre of mass and its pitch at one instant.
struct BodyState {
  Vec3 pos, vel, acc;
  double pitch = 0, pitch_rate = 0, pitch_acc = 0;
};

/// A trajectory that can be evaluated at any time (stand profile plus jitter).
class Motion {
 public:
  virtual ~Motion() = default;
  virtual BodyState at(double t) const = 0;
};

/// World position of a point fixed in the body at `offset` from the centre of mass.
Vec3 body_point(const BodyState& b, const Vec3& offset);

/// Local quadratic model of one sensor's path around t0 (position, velocity, acceleration),
/// accurate to the jerk term over a record (a few ms).
struct SensorTrack {
  double t0 = 0;
  Vec3 p, v, a;
  Vec3 at(double t) const {
    const double d = t - t0;
    return p + v * d + a * (0.5 * d * d);
  }
};
SensorTrack sensor_track(const BodyState& b, const Vec3& offset, double t0);

/// Specular (image-method) path length for a signal received at t_r: iterate
/// L = |X_rx(t_r) − mirror(X_tx(t_r − L/c))| six times, with exact Motion queries.
double specular_path(const Motion& m, const Vec3& tx_offset, const Vec3& rx_offset, double t_r, double c,
                     int iterations = 6);

/// Path tx → floor point s → rx for a signal received at t_r (three iterations on the tx leg).
/// Also returns the two legs (for obliquity and spreading).
struct ScatterPath {
  double r1 = 0, r2 = 0;
  double z_tx = 0, z_rx = 0;
};
ScatterPath scatter_path(const SensorTrack& tx, const SensorTrack& rx, const Vec3& s, double t_r, double c);

}  // namespace rig::sim
