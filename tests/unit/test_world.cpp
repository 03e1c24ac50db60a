// The simulator's world: the carriage trajectory (pieces, holds, stops), the surface layout along
// x, device clocks, the lift that follows thrust.
#include <catch2/catch.hpp>

#include "sim/world/world.hpp"

using namespace rig::sim;

TEST_CASE("trajectory pieces give position, velocity and acceleration at any time") {
  Trajectory t({0.1, 0.0});
  t.append(1.0, 0.5, {}, {2.0, 0.0});     // accelerate at 2 m/s² for 0.5 s
  t.append(0.0, 1.0, {1.0, 0.0}, {});     // cruise at 1 m/s (starts where the last ended)
  CHECK(t.at(0.5).pos.x == Approx(0.1));  // before: at rest
  CHECK(t.at(1.25).vel.x == Approx(0.5));
  CHECK(t.at(1.5).pos.x == Approx(0.1 + 0.25));
  CHECK(t.at(2.0).pos.x == Approx(0.1 + 0.25 + 0.5));
  CHECK(t.at(9.0).vel.x == Approx(0.0));  // after: at rest where it ended
  CHECK(t.at(9.0).pos.x == Approx(0.1 + 0.25 + 1.0));
  // A hold decelerates from where it is; a stop freezes there.
  const double rest = t.decelerate_from(2.0, 2.0);
  CHECK(rest == Approx(2.5));
  CHECK(t.at(3.0).pos.x == Approx(0.1 + 0.25 + 0.5 + 0.25));
  t.stop_at(2.25);
  CHECK(t.at(5.0).pos.x == Approx(t.at(2.25).pos.x));
  const Trajectory snap = t.snapshot(2.0, 2.3);
  CHECK(snap.at(2.1).pos.x == Approx(t.at(2.1).pos.x));
}

TEST_CASE("surface layout along x, device clocks, lift following thrust") {
  WorldConfig c;
  c.surfaces_dir = std::string(RIG_SOURCE_DIR) + "/fixtures/surfaces";
  c.layout = {{-0.40, -0.05, "carpet"}, {0.05, 0.40, "tile"}};
  c.clocks["natnet"] = {1000.0, 50.0, 0.0};
  World w(c, 1);
  CHECK(w.surface_at(-0.2) == "carpet");
  CHECK(w.surface_at(0.0) == "table");
  CHECK(w.surface_at(0.2) == "tile");
  w.set_default_surface("foam");
  CHECK(w.surface_at(0.0) == "foam");
  CHECK_THROWS_WITH(w.set_default_surface("lava"), Catch::Contains("unknown surface 'lava'"));
  CHECK(w.clock("natnet").local_exact(10.0) == Approx(1000.0 + 10.0 * (1 + 50e-6)));
  const double z0 = w.body(1.0).pos.z;
  w.set_thrust(1.0, c.airflow.hover_thrust);
  CHECK(w.body(1.0 + 5 * c.lift_tau_s).pos.z - z0 == Approx(c.platform.lift_at_hover_m).margin(2e-3));
}
