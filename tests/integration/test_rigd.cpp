// rigd end to end on the simulated rig: the demo sweep (two surfaces x two heights) runs, every
// kind of row lands in SQLite, the summary shows the paper's pattern; kill -9 mid-sweep and a
// restart with --resume continue at the first unfinished point with committed points intact.
#include <catch2/catch.hpp>

#include <cmath>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <filesystem>
#include <map>

#include "child_process.hpp"
#include "db_rows.hpp"
#include "rig/storage/store.hpp"
#include "sim_process.hpp"

namespace {

const std::string kSrc = RIG_SOURCE_DIR;

using Proc = rig::test::ChildProcess;

std::string temp_db() {
  char t[] = "/tmp/rigd-test-XXXXXX";
  REQUIRE(::mkdtemp(t));
  return std::string(t) + "/batrig.sqlite";
}

int count(const std::string& db, const std::string& sql) {
  auto d = rig::storage::Db::open(db, true);
  REQUIRE(d);
  int n = -1;
  rig::test::query(**d, sql, [&](const auto& r) { n = r[0] ? std::stoi(*r[0]) : 0; });
  return n;
}

std::vector<std::string> rigd(const std::string& mode, const std::string& db, const std::string& sweep = "demo",
                              const std::string& bench = "bench-sim.json") {
  return {RIG_BIN_DIR "/rigd",
          "--bench",
          kSrc + "/fixtures/" + bench,
          mode,
          kSrc + "/fixtures/sweeps/" + sweep + ".json",
          "--db",
          db,
          "--http",
          "127.0.0.1:0"};
}

}  // namespace

TEST_CASE("rigd runs the demo sweep on the simulated rig and stores every kind of row") {
  const std::string db = temp_db();
  Proc p(rigd("--run", db));
  const int code = p.wait();
  INFO(p.text());
  CHECK(code == 0);
  CHECK(count(db, "SELECT COUNT(*) FROM points WHERE status = 'done'") == 4);
  for (const char* t : {"pulses", "estimates", "mocap", "telemetry", "metrics", "alignment", "events"}) {
    INFO(t);
    CHECK(count(db, std::string("SELECT COUNT(*) FROM ") + t) > 0);
  }
  // Every point has all five methods; the changeovers were recorded as operator events.
  CHECK(count(db, "SELECT COUNT(*) FROM metrics") == 20);
  CHECK(count(db, "SELECT COUNT(*) FROM events WHERE kind = 'operator' AND who = 'sim-operator'") == 4);
  // The paper's pattern: ultrasound (batrig) beats optical flow on the featureless table,
  // optical flow does better on the carpet than on the table.
  auto mse = [&](const char* m, const char* surface) {
    auto d = rig::storage::Db::open(db, true);
    double v = -1;
    rig::test::query(
        **d,
        std::string("SELECT AVG(m.mse) FROM metrics m JOIN points p ON p.id = m.point_id WHERE m.method = '") + m +
            "' AND p.params_json LIKE '%\"surface\":\"" + surface + "\"%'",
        [&](const auto& r) { v = r[0] ? std::stod(*r[0]) : NAN; });  // NULL: no such point was graded
    return v;
  };
  CHECK(mse("batrig", "table") < mse("flow", "table"));
  CHECK(mse("flow", "carpet") < mse("flow", "table"));
  CHECK(mse("paper", "carpet") > mse("paper", "table"));
  CHECK_THAT(p.text(), Catch::Contains("MSE (m/s)^2 per method and surface"));
  // Time alignment against known truth: the simulated kit clock runs 40 ppm fast, so host time
  // per kit second is 40 ppm short. The tracker accumulates over the run: by the last point the
  // fit spans ~15 s of kit time.
  auto d = rig::storage::Db::open(db, true);
  std::vector<double> drift;
  rig::test::query(**d, "SELECT drift_ppm FROM alignment WHERE device = 'evalkit' ORDER BY point_id",
                   [&](const auto& r) { drift.push_back(std::stod(*r[0])); });
  REQUIRE(drift.size() == 4);
  CHECK(drift.back() == Approx(-40).margin(10));
  CHECK(count(db, "SELECT COUNT(*) FROM events WHERE detail_json LIKE '%measured_fop_hz%'") == 1);
}

TEST_CASE("the demo sweep through the Crazyradio code path gives the UDP run's results") {
  // The same seed over UDP and over the simulated dongle and rig-sim's Crazyflie radio. The rig
  // runs in real time, so two runs on one link differ at the edges of a point's recording window
  // (a pulse or a frame more or less) and in their MSEs; what the link must not change is the
  // rest: the points and their verdicts, every 10 ms telemetry sample exactly once, and each
  // method's MSE within the spread of two runs.
  struct Run {
    std::vector<std::string> points;         ///< "index status"
    std::vector<std::array<int, 3>> counts;  ///< pulses, mocap frames, telemetry samples
    std::map<std::string, double> mse;       ///< "index method" → MSE
    std::string text;
  };
  auto run = [&](const std::string& bench) {
    const std::string db = temp_db();
    Proc p(rigd("--run", db, "demo", bench));
    const int code = p.wait();
    INFO(p.text());
    CHECK(code == 0);
    Run r{{}, {}, {}, p.text()};
    auto d = rig::storage::Db::open(db, true);
    rig::test::query(**d,
                     "SELECT p.idx, p.status, (SELECT COUNT(*) FROM pulses WHERE point_id = p.id), (SELECT COUNT(*) "
                     "FROM mocap WHERE point_id = p.id), (SELECT COUNT(DISTINCT t) FROM telemetry WHERE point_id = "
                     "p.id), (SELECT COUNT(*) FROM telemetry WHERE point_id = p.id AND name = 'range.zrange'), "
                     "(SELECT MAX(t - prev) FROM (SELECT t, LAG(t) OVER (ORDER BY t) AS prev FROM telemetry WHERE "
                     "point_id = p.id AND name = 'range.zrange')) FROM points p ORDER BY p.idx",
                     [&](const auto& row) {
                       r.points.push_back(*row[0] + " " + *row[1]);
                       r.counts.push_back({std::stoi(*row[2]), std::stoi(*row[3]), std::stoi(*row[4])});
                       CHECK(*row[4] == *row[5]);          // no sample twice
                       CHECK(std::stod(*row[6]) < 0.015);  // none lost: 10 ms steps on the drone's clock
                     });
    rig::test::query(**d, "SELECT p.idx, m.method, m.mse FROM metrics m JOIN points p ON p.id = m.point_id",
                     [&](const auto& row) {
                       if (row[2]) r.mse[*row[0] + " " + *row[1]] = std::stod(*row[2]);
                     });
    return r;
  };
  const Run udp = run("bench-sim.json"), radio = run("bench-sim-radio.json");
  CHECK_THAT(radio.text, Catch::Contains("crazyflie: radio://0/80/2M/E7E7E7E7E7 through simulated Crazyradio PA"));
  CHECK_THAT(radio.text, Catch::Contains("safelink on"));
  REQUIRE(udp.points.size() == 4);
  CHECK(radio.points == udp.points);
  REQUIRE(radio.counts.size() == udp.counts.size());
  for (std::size_t i = 0; i < udp.counts.size(); ++i) {
    INFO("point " << i);
    for (std::size_t k = 0; k < 3; ++k) CHECK(std::abs(radio.counts[i][k] - udp.counts[i][k]) <= 2);
  }
  REQUIRE(udp.mse.size() >= 16);
  for (const auto& [key, m] : udp.mse) {
    INFO(key << ": UDP " << m);
    REQUIRE(radio.mse.count(key));
    // Two UDP runs under 4 busy loops differed by up to 31 % on a point (batrig 0.0013 vs 0.0009);
    // under ASan the radio run's onboard MSE was 0.0147 against UDP's 0.0097. Half, plus 0.002:
    // the same regime, which a lost or duplicated sample stream would leave.
    CHECK(std::abs(radio.mse.at(key) - m) <= 0.5 * std::max(m, radio.mse.at(key)) + 0.002);
  }
}

TEST_CASE("kill -9 mid-sweep, then --resume continues at the first unfinished point") {
  const std::string db = temp_db();
  int committed_pulses = 0;
  {
    Proc p(rigd("--run", db));
    // rigd logs a point's verdict once the writer has committed it.
    REQUIRE(p.read_until(", MSE batrig "));
    REQUIRE(count(db, "SELECT COUNT(*) FROM points WHERE status = 'done'") == 1);
    committed_pulses = count(db, "SELECT COUNT(*) FROM pulses");
    ::kill(p.pid(), SIGKILL);
  }
  Proc r(rigd("--resume", db));
  const int code = r.wait();
  INFO(r.text());
  CHECK(code == 0);
  CHECK_THAT(r.text(), Catch::Contains("resumed: 1 points already committed"));
  CHECK(count(db, "SELECT COUNT(*) FROM points WHERE status = 'done'") == 4);
  CHECK(count(db, "SELECT resumed FROM runs") == 1);
  CHECK(count(db, "SELECT COUNT(*) FROM pulses WHERE point_id = (SELECT MIN(id) FROM points)") <= committed_pulses);
  CHECK(count(db, "SELECT COUNT(*) FROM points WHERE status = 'recording'") == 0);
  auto d = rig::storage::Db::open(db, true);
  std::string check;
  rig::test::query(**d, "PRAGMA integrity_check", [&](const auto& row) { check = *row[0]; });
  CHECK(check == "ok");
}

TEST_CASE("a resumed run's outcome, exit code and table cover the points of both processes") {
  const std::string db = temp_db();
  {
    Proc p(rigd("--run", db, "paper"));
    // rigd logs a point's verdict once the writer has committed it.
    REQUIRE(p.read_until(", MSE batrig "));
    REQUIRE(count(db, "SELECT COUNT(*) FROM points WHERE status = 'done'") == 1);
    ::kill(p.pid(), SIGKILL);
  }
  Proc r(rigd("--resume", db, "paper"));
  const int code = r.wait();
  INFO(r.text());
  REQUIRE(count(db, "SELECT COUNT(*) FROM points WHERE status = 'done'") == 2);
  // The worst stored verdict, whichever process graded it.
  std::string worst = "pass", outcome;
  {
    auto d = rig::storage::Db::open(db, true);
    rig::test::query(**d, "SELECT outcome FROM points", [&](const auto& row) {
      REQUIRE(row[0]);
      if (*row[0] == "fail" || (*row[0] == "marginal" && worst == "pass")) worst = *row[0];
    });
    rig::test::query(**d, "SELECT outcome FROM runs", [&](const auto& row) {
      REQUIRE(row[0]);  // the resumed process finished the run
      outcome = *row[0];
    });
  }
  // On the simulated bench (seed 1) a point grades marginal: the case where the outcome used to
  // be "fail".
  CHECK(worst != "pass");
  CHECK(outcome == worst);
  CHECK(code == (worst == "pass" ? 0 : 1));
  // The table printed at the end holds both surfaces: the killed process's table point and the
  // resumed one's carpet point.
  const std::string out = r.text();
  const auto table = out.find("MSE (m/s)^2 per method and surface");
  REQUIRE(table != std::string::npos);
  const std::string header = out.substr(table, out.find('\n', out.find('\n', table) + 1) - table);
  CHECK_THAT(header, Catch::Contains("table") && Catch::Contains("carpet"));
}

TEST_CASE("rigd killed with the motors on: the firmware's e-stop watchdog stops them") {
  // The drone outlives rigd here: rig-sim runs on its own and rigd attaches to it.
  rig::test::SimProcess sim(kSrc + "/fixtures/sim.json");
  const std::string db = temp_db();
  Proc p({RIG_BIN_DIR "/rigd", "--bench", kSrc + "/fixtures/bench-sim.json", "--run",
          kSrc + "/fixtures/sweeps/demo.json", "--db", db, "--attach", sim.path("run_dir") + "/ready.json", "--http",
          "127.0.0.1:0"});
  const std::string ctl = sim.path("control");
  auto thrust = [&] { return rig::test::control(ctl, {{"cmd", "truth"}})["thrust"].get<double>(); };
  REQUIRE(p.read_until("point 1/4"));
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until && thrust() < 0.5) {  // control round trips
  }
  REQUIRE(thrust() > 0.5);
  ::kill(p.pid(), SIGKILL);
  const auto t_kill = std::chrono::steady_clock::now();
  until = t_kill + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < until && thrust() > 0) {
  }
  const double stopped_after = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
  WARN("motors stopped " << stopped_after * 1e3 << " ms after kill -9 of rigd");
  CHECK(thrust() == 0.0);
  CHECK((rig::test::control(ctl, {{"cmd", "truth"}})["cf_supervisor"].get<int>() & 64) != 0);  // locked
}
