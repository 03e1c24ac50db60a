// The JSON files people write: bench, sweep (then planned on the simulated bench), job,
// scenario, surface and the simulator's world config; and a point's stored recording context. The first input byte
// picks the reader, the rest is the file. A file that is not valid JSON is refused by the parser; one that is gets
// either a value or a std::runtime_error / std::invalid_argument naming the file. Anything else
// escaping (a JSON library type error, an out_of_range) is a reader bug: the technician would
// see a message that names neither the file nor the field.
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "fuzz_support.hpp"
#include "rig/analysis/recording_context.hpp"
#include "rig/jobs/job_file.hpp"
#include "rig/sweep/bench.hpp"
#include "rig/sweep/sweep.hpp"
#include "sim/acoustics/scenario.hpp"
#include "sim/acoustics/surface.hpp"
#include "sim/world/world.hpp"

namespace {

const std::string kFixtures = RIG_SOURCE_DIR "/fixtures";
const std::string kOrigin = "fuzz.json";

const rig::sweep::Bench& sim_bench() {
  static const rig::sweep::Bench b = rig::sweep::load_bench(kFixtures + "/bench-sim.json");
  return b;
}

void sweep_and_plan(const nlohmann::json& j) {
  const rig::sweep::Sweep s = rig::sweep::sweep_from_json(j, kOrigin);
  const rig::sweep::Plan p = rig::sweep::plan(s, sim_bench(), "table", 0.4);
  FUZZ_CHECK(std::isfinite(p.duration_s) && p.duration_s >= 0);
}

const std::function<void(const nlohmann::json&)> kReaders[] = {
    [](const nlohmann::json& j) { (void)rig::sweep::bench_from_json(j, kOrigin); },
    sweep_and_plan,
    [](const nlohmann::json& j) { (void)rig::jobs::job_from_json(j, kOrigin); },
    [](const nlohmann::json& j) { (void)rig::sim::scenario_from_json(j, kOrigin, kFixtures + "/scenarios"); },
    [](const nlohmann::json& j) { (void)rig::sim::surface_from_json(j, kOrigin); },
    [](const nlohmann::json& j) { (void)rig::sim::world_config_from_json(j, kOrigin, kFixtures); },
    // A stored point's recording context (points.recording_json), as rescoring reads it back.
    [](const nlohmann::json& j) {
      try {
        rig::analysis::PointRecording r;
        (void)rig::analysis::recording_from_context(j, r);
      } catch (const std::invalid_argument& e) {  // it names the context, not a file
        FUZZ_CHECK(std::string(e.what()).find("recording context") != std::string::npos);
      }
    },
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1 || size > 64 * 1024) return 0;
  const auto& read = kReaders[data[0] % std::size(kReaders)];
  const nlohmann::json j = nlohmann::json::parse(rig::fuzz::as_view(data + 1, size - 1), nullptr, false);
  if (j.is_discarded()) return 0;
  try {
    read(j);
  } catch (const std::runtime_error& e) {
    FUZZ_CHECK(std::string(e.what()).find(kOrigin) != std::string::npos);
  } catch (const std::invalid_argument& e) {
    FUZZ_CHECK(std::string(e.what()).find(kOrigin) != std::string::npos);
  } catch (const nlohmann::json::exception& e) {
    std::fprintf(stderr, "a JSON library error escaped a reader: %s\n", e.what());
    FUZZ_CHECK(!"a JSON library error escaped a reader");
  }
  return 0;
}
