// Signal-model speed on one core: pulse pairs synthesised per second of wall time, divided by the
// physical pair rate at the scenario's height (one A→B and one B→A record each 340 samples at
// f_op/2 plus the kit's overhead: about 100 pairs/s at 0.56 m). Targets (issue 2): ≥ 100× on the
// table, ≥ 3× on the carpet. Prints measured figures only.
#include <chrono>
#include <cstdio>

#include "sim/acoustics/scenario.hpp"

using namespace rig;
using Clock = std::chrono::steady_clock;

namespace {

void bench(const char* file, int records) {
  const auto sc = sim::load_scenario(std::string(RIG_SOURCE_DIR) + "/fixtures/scenarios/" + file);
  auto motion = sim::make_motion(sc);
  sim::IqModel model(sc.acoustics, sim::make_sensors(sc), sc.surface, sc.seed);
  const auto cond = sc.airflow.conditions(sc.thrust, sc.air);
  const double interval = sc.record_interval_s();
  sim::SynthRecord rec;
  std::size_t scatterers = 0;
  // Start after the static lead so the carriage is moving.
  const double t0 = sc.static_lead_s + 0.5;
  for (int k = 0; k < 20; ++k)
    model.synthesize(*motion, cond, k % 2, 1 - k % 2, t0 + k * interval, sc.pulses.odr_div, sc.pulses.samples, rec);
  const auto start = Clock::now();
  for (int k = 0; k < records; ++k) {
    model.synthesize(*motion, cond, k % 2, 1 - k % 2, t0 + (20 + k) * interval, sc.pulses.odr_div, sc.pulses.samples,
                     rec);
    scatterers += model.last_scatterers();
  }
  const double s = std::chrono::duration<double>(Clock::now() - start).count();
  const double pairs_per_s = records / 2.0 / s;
  const double physical = 1.0 / (2 * interval);
  std::printf(
      "  %-7s h %.2f m: %8.0f pairs/s wall, physical %5.1f pairs/s -> %6.1fx real time"
      "  (%.0f us/record, %.0f scatterers/record)\n",
      sc.surface.name.c_str(), sc.stand.height_m, pairs_per_s, physical, pairs_per_s / physical, s / records * 1e6,
      static_cast<double>(scatterers) / records);
}

}  // namespace

int main() {
  std::printf("IQ signal model, one core\n");
  bench("paper_table.json", 40000);
  bench("paper_carpet.json", 3000);
  return 0;
}
