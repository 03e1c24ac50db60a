// E-stop latency on the simulated rig (issue 4 target: motion and motors stopped within 100 ms).
// Each trial starts rigd on the demo sweep, waits until the stand is moving with the motors at the
// point's thrust, sends POST /api/v1/estop to rigd and polls the simulator's ground truth
// (control round trips of well under a millisecond) for: motors at zero thrust, the stand in feed
// hold (GRBL's "Hold" state: deceleration has begun), and the carriage at rest. The stop is timed
// from just before the request is written; the figures include rigd's reply path.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "child_process.hpp"
#include "rigd_process.hpp"
#include "sim_process.hpp"

namespace {
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct Trial {
  double motors_ms = -1, hold_ms = -1, rest_ms = -1, speed_mps = 0;
};

std::optional<Trial> trial(const std::string& dir, int k) {
  const std::string src = RIG_SOURCE_DIR, bin = RIG_BIN_DIR;
  // rig-sim runs on its own (rigd attaches): rigd exits after an e-stop, the carriage keeps
  // decelerating, and the simulator must stay up to show it.
  rig::test::SimProcess simp(src + "/fixtures/sim.json", static_cast<uint64_t>(k + 1));
  rig::test::Rigd d({"--run", src + "/fixtures/sweeps/demo.json", "--db", dir + "/e" + std::to_string(k) + ".sqlite",
                     "--attach", simp.path("run_dir") + "/ready.json"});
  if (!d.read_until("point 1/", 60)) return std::nullopt;
  const std::string sim = simp.path("control");
  auto truth = [&] { return rig::test::control(sim, {{"cmd", "truth"}}); };
  // Motors at thrust and the carriage in the middle of a leg (cruising, not accelerating).
  const auto until = Clock::now() + std::chrono::seconds(60);
  nlohmann::json t;
  do {
    t = truth();
  } while (Clock::now() < until && !(t["thrust"].get<double>() > 0.5 && std::abs(t["vx_mps"].get<double>()) > 0.3));
  if (Clock::now() >= until) return std::nullopt;
  Trial r;
  r.speed_mps = std::abs(t["vx_mps"].get<double>());
  const auto t0 = Clock::now();
  d.api("POST", "/api/v1/estop", {{"who", "bench"}});
  while (ms_since(t0) < 3000 && (r.motors_ms < 0 || r.hold_ms < 0 || r.rest_ms < 0)) {
    t = truth();
    const double now = ms_since(t0);
    if (r.motors_ms < 0 && t["thrust"].get<double>() == 0.0) r.motors_ms = now;
    if (r.hold_ms < 0 && t["stand_state"].get<std::string>().rfind("Hold", 0) == 0) r.hold_ms = now;
    if (r.rest_ms < 0 && std::abs(t["vx_mps"].get<double>()) < 1e-6) r.rest_ms = now;
  }
  return r;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  char t[] = "/tmp/batrig-bench-estop-XXXXXX";
  const std::string dir = ::mkdtemp(t);
  std::vector<double> motors, hold, rest;
  std::printf(
      "e-stop through rigd's REST API (POST /api/v1/estop) while the stand cruises with motors on (%d trials)\n", n);
  for (int k = 0; k < n; ++k) {
    const auto r = trial(dir, k);
    if (!r) {
      std::printf("  trial %d: rigd did not reach a moving point\n", k + 1);
      return 1;
    }
    std::printf("  trial %d at %.2f m/s: motors off %6.1f ms, feed hold %6.1f ms, carriage at rest %6.1f ms\n", k + 1,
                r->speed_mps, r->motors_ms, r->hold_ms, r->rest_ms);
    motors.push_back(r->motors_ms);
    hold.push_back(r->hold_ms);
    rest.push_back(r->rest_ms);
  }
  std::printf(
      "  median: motors off %.1f ms, feed hold %.1f ms, at rest %.1f ms; worst: %.1f / %.1f / %.1f ms "
      "(target: motion and motors stopped within 100 ms)\n",
      median(motors), median(hold), median(rest), *std::max_element(motors.begin(), motors.end()),
      *std::max_element(hold.begin(), hold.end()), *std::max_element(rest.begin(), rest.end()));
  std::filesystem::remove_all(dir);
  return 0;
}
