#include "sim/acoustics/kinematics.hpp"

namespace rig::sim {

Vec3 body_point(const BodyState& b, const Vec3& o) {
  const double c = std::cos(b.pitch), s = std::sin(b.pitch);
  return b.pos + Vec3{o.x * c + o.z * s, o.y, -o.x * s + o.z * c};
}

SensorTrack sensor_track(const BodyState& b, const Vec3& o, double t0) {
  const double c = std::cos(b.pitch), s = std::sin(b.pitch);
  const Vec3 r{o.x * c + o.z * s, o.y, -o.x * s + o.z * c};  // R·o
  const Vec3 dr{-o.x * s + o.z * c, 0, -o.x * c - o.z * s};  // dR/dθ·o
  const double w = b.pitch_rate;
  SensorTrack t;
  t.t0 = t0;
  t.p = b.pos + r;
  t.v = b.vel + dr * w;
  // d²(R·o)/dt² = α·R'o − ω²·R·o (in the x-z plane; y is not rotated).
  const Vec3 r_xz{r.x, 0, r.z};
  t.a = b.acc + dr * b.pitch_acc - r_xz * (w * w);
  return t;
}

double specular_path(const Motion& m, const Vec3& tx_off, const Vec3& rx_off, double t_r, double c, int iterations) {
  const Vec3 rx = body_point(m.at(t_r), rx_off);
  double t_e = t_r - 2.0 * rx.z / c;
  double len = 0;
  for (int i = 0; i < iterations; ++i) {
    Vec3 tx = body_point(m.at(t_e), tx_off);
    tx.z = -tx.z;  // image of the transmitter in the floor
    len = (rx - tx).norm();
    t_e = t_r - len / c;
  }
  return len;
}

ScatterPath scatter_path(const SensorTrack& tx, const SensorTrack& rx, const Vec3& s, double t_r, double c) {
  ScatterPath p;
  const Vec3 xr = rx.at(t_r);
  p.r2 = (xr - s).norm();
  p.z_rx = xr.z;
  const double t_s = t_r - p.r2 / c;
  double t_e = t_s - xr.z / c;
  Vec3 xt;
  for (int i = 0; i < 3; ++i) {
    xt = tx.at(t_e);
    p.r1 = (s - xt).norm();
    t_e = t_s - p.r1 / c;
  }
  p.z_tx = xt.z;
  return p;
}

}  // namespace rig::sim
