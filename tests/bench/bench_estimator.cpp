// Estimator speed: µs per pulse pair (2 × 340 IQ) on one core, table and carpet recordings, with
// the Red Swallow parser's throughput alongside (what the daemon pays to decode the same data).
// Target (issue 2): ≤ 20 µs per pair. Prints measured figures only; no thresholds.
#include <chrono>
#include <cstdio>
#include <sstream>

#include "rig/analysis/estimator.hpp"
#include "sim/acoustics/scenario.hpp"

using namespace rig;
using Clock = std::chrono::steady_clock;

namespace {

struct Data {
  protocols::RsHeader header;
  std::vector<protocols::RsRecord> records;
  std::string text;
};

Data record(const std::string& file, double seconds) {
  auto sc = sim::load_scenario(std::string(RIG_SOURCE_DIR) + "/fixtures/scenarios/" + file);
  sc.duration_s = seconds;
  std::ostringstream log;
  sim::generate_recording(sc, {&log, nullptr, nullptr});
  Data d;
  d.text = log.str();
  protocols::RedSwallowParser p;
  p.feed(d.text);
  p.finish();
  while (auto e = p.poll())
    if (auto* r = std::get_if<protocols::RsRecord>(&*e)) d.records.push_back(std::move(*r));
  d.header = p.header();
  return d;
}

void bench(const char* name, const Data& d) {
  // Estimator: several passes, best of them (the least disturbed by the rest of the machine).
  double best = 1e9;
  std::size_t pairs = 0;
  for (int rep = 0; rep < 5; ++rep) {
    analysis::EstimatorConfig cfg;
    analysis::VelocityEstimator est(cfg, d.header);
    std::vector<analysis::Estimate> out;
    out.reserve(d.records.size());
    const auto t0 = Clock::now();
    for (const auto& r : d.records) est.push(r, out);
    est.finish(out);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    pairs = out.size();
    best = std::min(best, s);
  }
  const double us = best / static_cast<double>(pairs) * 1e6;
  // Parser on the same text.
  double pbest = 1e9;
  for (int rep = 0; rep < 3; ++rep) {
    protocols::RedSwallowParser p;
    const auto t0 = Clock::now();
    p.feed(d.text);
    p.finish();
    std::size_t n = 0;
    while (auto e = p.poll()) n += std::holds_alternative<protocols::RsRecord>(*e);
    pbest = std::min(pbest, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  std::printf(
      "  %-8s %7zu pairs  estimator %6.2f us/pair  %9.0f pairs/s  (%.2fx the 20 us budget)"
      "   parser %6.1f MB/s, %6.2f us/record\n",
      name, pairs, us, 1e6 / us, us / 20.0, d.text.size() / pbest / 1e6,
      pbest / static_cast<double>(d.records.size()) * 1e6);
}

}  // namespace

int main() {
  std::printf("Velocity estimator, one core (pairs of 2 x 340 IQ samples)\n");
  bench("table", record("paper_table.json", 20));
  bench("carpet", record("paper_carpet.json", 10));
  return 0;
}
