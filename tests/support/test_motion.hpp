#pragma once
// Simple analytic trajectories for tests: constant velocity (with optional vertical velocity)
// and constant pitch rate about the centre of mass.
#include "sim/acoustics/kinematics.hpp"

namespace rig::test {

struct LinearMotion final : sim::Motion {
  sim::Vec3 p0, v;
  double pitch0 = 0, pitch_rate = 0;
  LinearMotion(sim::Vec3 p, sim::Vec3 vel, double w = 0) : p0(p), v(vel), pitch_rate(w) {}
  sim::BodyState at(double t) const override {
    sim::BodyState b;
    b.pos = p0 + v * t;
    b.vel = v;
    b.pitch = pitch0 + pitch_rate * t;
    b.pitch_rate = pitch_rate;
    return b;
  }
};

}  // namespace rig::test
