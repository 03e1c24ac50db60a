#include "sim/world/trajectory.hpp"

#include <algorithm>
#include <cmath>

namespace rig::sim {

KinematicState Trajectory::at(double t) const {
  if (pieces_.empty() || t < pieces_.front().t0) return {rest_, {}, {}};
  auto it = std::upper_bound(pieces_.begin(), pieces_.end(), t, [](double tt, const Piece& p) { return tt < p.t0; });
  const Piece& p = *(it - 1);
  if (t >= p.t1) {
    // In a gap after this piece (or after the last one): at rest where it ended.
    return {p.pos(p.t1), {}, {}};
  }
  return {p.pos(t), p.vel(t), p.a};
}

Axes2 Trajectory::end_position() const {
  return pieces_.empty() ? rest_ : pieces_.back().pos(pieces_.back().t1);
}

void Trajectory::append(double t0, double duration, Axes2 v0, Axes2 a) {
  const double start = std::max(t0, end_time());
  pieces_.push_back({start, start + duration, end_position(), v0, a});
}

void Trajectory::stop_at(double t) {
  const Axes2 p = at(t).pos;
  while (!pieces_.empty() && pieces_.back().t0 >= t) pieces_.pop_back();
  if (!pieces_.empty() && pieces_.back().t1 > t) pieces_.back().t1 = t;
  if (pieces_.empty()) rest_ = p;
}

double Trajectory::decelerate_from(double t, double decel) {
  const KinematicState s = at(t);
  stop_at(t);
  const double speed = std::hypot(s.vel.x, s.vel.z);
  if (speed <= 0) return t;
  const double dur = speed / decel;
  const Axes2 a{-s.vel.x / dur, -s.vel.z / dur};
  pieces_.push_back({t, t + dur, s.pos, s.vel, a});
  return t + dur;
}

void Trajectory::trim_before(double t) {
  while (pieces_.size() > 1 && pieces_.front().t1 < t) {
    rest_ = pieces_.front().pos(pieces_.front().t1);
    pieces_.pop_front();
  }
}

Trajectory Trajectory::snapshot(double t0, double t1) const {
  Trajectory out(at(t0).pos);
  for (const auto& p : pieces_)
    if (p.t1 >= t0 && p.t0 <= t1) out.pieces_.push_back(p);
  return out;
}

void Trajectory::set_position(double t, Axes2 p) {
  stop_at(t);
  pieces_.push_back({t, t, p, {}, {}});
}

}  // namespace rig::sim
