// Physics across devices: the eval kit's echoes follow the stand carriage. The stand moves at a
// commanded speed (Grbl over its pseudo-terminal), the kit streams binary records (its own
// pseudo-terminal), and batrig's estimator recovers the speed from the IQ.
#include <catch2/catch.hpp>

#include <numeric>

#include "protocols/evalkit.hpp"
#include "protocols/grbl.hpp"
#include "rig/analysis/estimator.hpp"
#include "sim_process.hpp"

using namespace rig;
namespace ek = protocols::evalkit;

namespace {

const std::string kConfig = std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json";

std::vector<ek::BinaryRecord> run_kit(test::SerialClient& kit, const std::string& start) {
  kit.write(start + "\n");
  std::vector<ek::BinaryRecord> frames;
  auto decode = [&](const std::string& b) {
    ek::KitStreamDecoder d;
    d.feed(b);
    frames.clear();
    bool done = false;
    while (auto it = d.poll()) {
      if (auto* f = std::get_if<ek::KitStreamDecoder::Frame>(&*it)) frames.push_back(f->record);
      if (auto* l = std::get_if<ek::KitStreamDecoder::Line>(&*it)) done = done || l->text.rfind("#rig done", 0) == 0;
    }
    return done;
  };
  decode(kit.read_until(decode));
  return frames;
}

std::string grbl(test::SerialClient& s, const std::string& line) {
  s.write(line);
  return s.read_until([](const std::string& b) {
    return b.find("ok\r\n") != std::string::npos || b.find("error:") != std::string::npos;
  });
}

protocols::grbl::Status status(test::SerialClient& s) {
  s.write("?");
  const auto r = s.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  return *protocols::grbl::parse_status(r.substr(r.rfind('<')));
}

}  // namespace

TEST_CASE("eval-kit echoes follow the carriage's commanded speed") {
  test::SimProcess sim(kConfig);
  test::SerialClient stand(sim.path("stand")), kit(sim.path("evalkit"));
  stand.write("?");
  stand.read_until([](const std::string& b) { return b.find(">\r\n") != std::string::npos; });
  stand.write("\x18");
  stand.read_line_with("unlock");
  REQUIRE_THAT(grbl(stand, "$H\n"), Catch::EndsWith("ok\r\n"));

  kit.write("!mode binary\n!cfg samples=330 first=250 count=80\n");
  kit.read_line_with("#rig ok cfg");
  const auto still = run_kit(kit, "!start count=60");
  REQUIRE(still.size() == 120);

  REQUIRE_THAT(grbl(stand, "G1 X-700 F30000\n"), Catch::EndsWith("ok\r\n"));  // 0.5 m/s toward -x
  for (int i = 0; i < 5000 && status(stand).pos[0] > -100; ++i) {
  }
  const auto moving = run_kit(kit, "!start count=60");
  REQUIRE(moving.size() == 120);
  CHECK(status(stand).state == "Run");  // still cruising when the kit finished

  protocols::RsHeader h;
  for (int id : {0, 1}) {
    protocols::RsSensorInfo s;
    s.id = id;
    s.fop_hz = 175000;
    s.nb_samples = 330;
    s.first_skipped = 250;
    s.range_cm = protocols::rs_range_labels(330 * 343.0 / 87500 / 2 * 1000, 330, 250, 1);
    h.sensors.push_back(s);
  }
  analysis::EstimatorConfig cfg;
  cfg.temperature_c = 22;
  cfg.humidity_pct = 45;
  cfg.calib_static_s = 100;
  analysis::VelocityEstimator cal(cfg, h);
  std::vector<analysis::Estimate> out;
  for (const auto& f : still) cal.push(ek::to_rs_record(f), out);
  cal.finish(out);
  REQUIRE(cal.phi0_batrig());
  cfg.calib_static_s = 0;
  cfg.phi0_batrig_rad = *cal.phi0_batrig();
  cfg.phi0_paper_rad = *cal.phi0_paper();
  analysis::VelocityEstimator est(cfg, h);
  out.clear();
  for (const auto& f : moving) est.push(ek::to_rs_record(f), out);
  est.finish(out);
  std::vector<double> v;
  for (const auto& e : out)
    if (e.accepted()) v.push_back(e.v_raw);
  REQUIRE(v.size() > 40);
  const double mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  INFO("mean " << mean << " from " << v.size() << " pairs");
  CHECK(mean == Approx(-0.5).margin(0.05));
  CHECK(out.front().height_m == Approx(0.56).margin(0.02));
}
