// rigd's REST API under load, with a database of ≥ 1 million pulse pairs and a sweep writing:
//   - p50/p95 latency of the run listing (plain and filtered), a run's metrics, a point's time series;
//   - the status route's throughput under wrk (a second process on loopback);
//   - the sweep's pulse-pair rate with wrk hammering the status route, as a ratio to the same sweep
//     without load, measured in this run.
//
//   bench_api [DB] [--pairs N]      (scripts/bench-api builds, installs wrk and runs it)
// The database is filled once (synthetic runs shaped like real ones: 1000 pairs per point, with
// estimates, series, metrics) and reused on later runs.
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/http/client.hpp"
#include "rig/storage/store.hpp"
#include "rigd_process.hpp"

namespace {

using Clock = std::chrono::steady_clock;

int64_t count(sqlite3* db, const char* sql) {
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(db, sql, -1, &s, nullptr);
  int64_t n = 0;
  if (sqlite3_step(s) == SQLITE_ROW) n = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  return n;
}

// Synthetic history: runs of 5 points, 1000 pulse pairs each (64-sample IQ records), estimates,
// ground-truth/flow/onboard series and metrics, so the queries touch realistic row counts.
void fill(const std::string& path, int64_t pairs) {
  { auto w = rig::storage::Writer::open(path); }  // creates and migrates the schema
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_exec(db, "PRAGMA journal_mode=WAL; PRAGMA synchronous=OFF;", nullptr, nullptr, nullptr);
  const int64_t have = count(db, "SELECT COUNT(*) FROM pulses") / 2;
  if (have >= pairs) {
    std::printf("database %s: %lld pulse pairs already\n", path.c_str(), static_cast<long long>(have));
    sqlite3_close(db);
    return;
  }
  std::printf("filling %s to %lld pulse pairs ...\n", path.c_str(), static_cast<long long>(pairs));
  std::fflush(stdout);
  auto prep = [&](const char* sql) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db, sql, -1, &s, nullptr) != SQLITE_OK) std::fprintf(stderr, "%s\n", sqlite3_errmsg(db));
    return s;
  };
  sqlite3_stmt* run = prep(
      "INSERT INTO runs(created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, status, outcome, "
      "finished_at) VALUES (?, ?, '{}', 'sim', '{}', '{\"batrig\":\"bench\"}', 'finished', ?, ?)");
  sqlite3_stmt* point =
      prep("INSERT INTO points(run_id, idx, params_json, status, outcome) VALUES (?,?,?,'done','pass')");
  sqlite3_stmt* pulse = prep("INSERT INTO pulses VALUES (?,?,?,?,?,?,192,?)");
  sqlite3_stmt* est = prep(
      "INSERT INTO estimates(point_id, seq, t, v_paper, v_raw, v, coherence, snr_db, height_m, reject, paper_reject, "
      "v_truth, phase_a, phase_b) VALUES (?,?,?,?,?,?,0.99,25,0.56,'none','none',?,?,?)");
  sqlite3_stmt* ser = prep("INSERT INTO series VALUES (?,?,?,?)");
  sqlite3_stmt* met = prep("INSERT INTO metrics VALUES (?,?,1000,0,?,?,0,?,?,0,'pass')");
  std::mt19937 rng(7);
  std::normal_distribution<double> n01;
  std::vector<int16_t> iq(128);
  const char* surfaces[] = {"table", "carpet"};
  const double heights[] = {0.3, 0.56, 1.0};
  sqlite3_exec(db, "BEGIN", nullptr, nullptr, nullptr);
  for (int64_t done = have, r = 0; done < pairs; ++r) {
    char day[40];
    std::snprintf(day, sizeof day, "2026-%02d-%02dT10:00:00Z", static_cast<int>(1 + r / 28 % 12),
                  static_cast<int>(1 + r % 28));
    sqlite3_bind_text(run, 1, day, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(run, 2, r % 3 ? "paper" : "demo", -1, SQLITE_STATIC);
    sqlite3_bind_text(run, 3, r % 7 ? "pass" : "fail", -1, SQLITE_STATIC);
    sqlite3_bind_text(run, 4, day, -1, SQLITE_TRANSIENT);
    sqlite3_step(run);
    sqlite3_reset(run);
    const int64_t run_id = sqlite3_last_insert_rowid(db);
    for (int p = 0; p < 5 && done < pairs; ++p, done += 1000) {
      const nlohmann::json params = {{"index", p},
                                     {"surface", surfaces[(r + p) % 2]},
                                     {"height_m", heights[p % 3]},
                                     {"speed_mps", 0.6},
                                     {"thrust", 0.6},
                                     {"repeat", 0}};
      const std::string pj = params.dump();
      sqlite3_bind_int64(point, 1, run_id);
      sqlite3_bind_int(point, 2, p);
      sqlite3_bind_text(point, 3, pj.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_step(point);
      sqlite3_reset(point);
      const int64_t pid = sqlite3_last_insert_rowid(db);
      for (int k = 0; k < 2000; ++k) {  // 1000 pairs
        for (auto& x : iq) x = static_cast<int16_t>(n01(rng) * 300);
        const double t = 100.0 * static_cast<double>(pid) + k * 0.005;
        sqlite3_bind_int64(pulse, 1, pid);
        sqlite3_bind_int(pulse, 2, k);
        sqlite3_bind_int(pulse, 3, k % 2);
        sqlite3_bind_int(pulse, 4, 1 - k % 2);
        sqlite3_bind_int64(pulse, 5, static_cast<int64_t>(t * 1e6));
        sqlite3_bind_double(pulse, 6, t);
        sqlite3_bind_blob(pulse, 7, iq.data(), static_cast<int>(iq.size() * 2), SQLITE_STATIC);
        sqlite3_step(pulse);
        sqlite3_reset(pulse);
        if (k % 2) {
          const double v = 0.6 * std::sin(t), e = 0.02 * n01(rng);
          sqlite3_bind_int64(est, 1, pid);
          sqlite3_bind_int(est, 2, k);
          sqlite3_bind_double(est, 3, t);
          sqlite3_bind_double(est, 4, v + 5 * e);
          sqlite3_bind_double(est, 5, v + 2 * e);
          sqlite3_bind_double(est, 6, v + e);
          sqlite3_bind_double(est, 7, v);
          sqlite3_bind_double(est, 8, std::fmod(t, 6.28) - 3.14);
          sqlite3_bind_double(est, 9, std::fmod(t + 1, 6.28) - 3.14);
          sqlite3_step(est);
          sqlite3_reset(est);
          for (const char* kind : {"truth", "flow", "onboard"}) {
            sqlite3_bind_int64(ser, 1, pid);
            sqlite3_bind_text(ser, 2, kind, -1, SQLITE_STATIC);
            sqlite3_bind_double(ser, 3, t);
            sqlite3_bind_double(ser, 4, v + 0.1 * n01(rng));
            sqlite3_step(ser);
            sqlite3_reset(ser);
          }
        }
      }
      for (const char* m : {"paper", "batrig", "batrig_raw", "flow", "onboard"}) {
        const double mse = std::abs(0.01 * (1 + n01(rng)));
        sqlite3_bind_int64(met, 1, pid);
        sqlite3_bind_text(met, 2, m, -1, SQLITE_STATIC);
        sqlite3_bind_double(met, 3, mse);
        sqlite3_bind_double(met, 4, std::sqrt(mse));
        sqlite3_bind_double(met, 5, std::sqrt(mse));
        sqlite3_bind_double(met, 6, mse);
        sqlite3_step(met);
        sqlite3_reset(met);
      }
    }
    if (r % 20 == 19) {
      sqlite3_exec(db, "COMMIT; BEGIN", nullptr, nullptr, nullptr);
    }
  }
  sqlite3_exec(db, "COMMIT", nullptr, nullptr, nullptr);
  for (auto* s : {run, point, pulse, est, ser, met}) sqlite3_finalize(s);
  std::printf("  %lld runs, %lld points, %lld pulse pairs\n",
              static_cast<long long>(count(db, "SELECT COUNT(*) FROM runs")),
              static_cast<long long>(count(db, "SELECT COUNT(*) FROM points")),
              static_cast<long long>(count(db, "SELECT COUNT(*) FROM pulses") / 2));
  sqlite3_close(db);
}

struct Lat {
  double p50 = 0, p95 = 0, max = 0;
};
Lat measure(const rig::http::Url& u, const std::string& target, int n) {
  std::vector<double> ms;
  for (int i = 0; i < n; ++i) {
    const auto t0 = Clock::now();
    auto r = rig::http::request(u, "GET", target);
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (!r || r->status != 200) {
      std::fprintf(stderr, "%s: %s\n", target.c_str(),
                   r ? std::to_string(r->status).c_str() : r.error().message.c_str());
      return {};
    }
  }
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms[static_cast<std::size_t>(0.95 * (ms.size() - 1))], ms.back()};
}

// Runs the demo sweep (simulated operator) and returns each point's pair rate, in plan order.
std::vector<double> sweep_rates(rig::test::Rigd& d, const std::function<void()>& during) {
  auto sub = d.api("POST", "/api/v1/runs", {{"file", "demo.json"}, {"operator", "sim"}});
  if (sub.status != 201) {
    std::fprintf(stderr, "submit: %s\n", sub.raw.c_str());
    return {};
  }
  std::vector<double> rates;
  std::thread events([&] {
    rig::http::Url u;
    u.port = static_cast<uint16_t>(d.port());
    rig::http::stream_events(
        u, "/api/v1/events", {},
        [&](const std::string& ev, const std::string& data) {
          const auto j = nlohmann::json::parse(data);
          if (ev == "point" && j["data"]["run"] == sub.body["run"]) rates.push_back(j["data"].value("pair_rate", 0.0));
          if (ev == "state" && j["data"].value("event", "") == "finished" && j["data"]["run"] == sub.body["run"])
            return false;
          return true;
        },
        300);
  });
  during();
  events.join();
  return rates;
}

}  // namespace

int main(int argc, char** argv) {
  std::string db = "build/bench/api-bench.sqlite";
  int64_t pairs = 1000000;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--pairs" && i + 1 < argc)
      pairs = std::atoll(argv[++i]);
    else
      db = a;
  }
  std::filesystem::create_directories(std::filesystem::path(db).parent_path());
  fill(db, pairs);

  rig::test::Rigd d({"--serve", "--db", db});
  rig::http::Url u;
  u.port = static_cast<uint16_t>(d.port());
  auto runs = d.api("GET", "/api/v1/runs?limit=1");
  const int64_t run = runs.body["runs"][0]["id"];
  auto one = d.api("GET", "/api/v1/runs/" + std::to_string(run - 1));
  const int64_t point = one.body["points"][0]["id"];

  std::printf("\nrigd REST API, database of %lld pulse pairs, the demo sweep writing meanwhile\n",
              static_cast<long long>(pairs));
  // Sweep 1: latencies measured while it writes (sequential requests: light load).
  struct Row {
    const char* name;
    std::string target;
    double target_ms;
    Lat lat;
  };
  std::vector<Row> rows = {
      {"run listing (50 newest)", "/api/v1/runs?limit=50", 20, {}},
      {"run listing, filtered (surface, q)", "/api/v1/runs?surface=carpet&q=paper&limit=50", 20, {}},
      {"run metrics (run with 5 points)", "/api/v1/runs/" + std::to_string(run - 1), 20, {}},
      {"point time series (1000 pairs)", "/api/v1/points/" + std::to_string(point) + "/series", 50, {}},
      {"point time series, max_points=500",
       "/api/v1/points/" + std::to_string(point) + "/series?max_points=500",
       50,
       {}}};
  const auto base = sweep_rates(d, [&] {
    for (auto& r : rows) r.lat = measure(u, r.target, 200);
  });
  std::printf("  %-38s %9s %9s %9s %9s\n", "route", "p50 ms", "p95 ms", "max ms", "target");
  for (const auto& r : rows)
    std::printf("  %-38s %9.2f %9.2f %9.2f %7.0f ms%s\n", r.name, r.lat.p50, r.lat.p95, r.lat.max, r.target_ms,
                r.lat.p95 <= r.target_ms ? "" : "  (over)");

  // Sweep 2: the same sweep with wrk on the status route throughout.
  std::string wrk_out;
  const auto loaded = sweep_rates(d, [&] {
    const std::string cmd =
        "wrk -t1 -c16 -d20s --latency http://127.0.0.1:" + std::to_string(d.port()) + "/api/v1/status 2>&1";
    FILE* f = ::popen(cmd.c_str(), "r");
    char b[512];
    while (f && std::fgets(b, sizeof b, f)) wrk_out += b;
    if (f) ::pclose(f);
  });
  double rps = 0;
  if (auto p = wrk_out.find("Requests/sec:"); p != std::string::npos) rps = std::atof(wrk_out.c_str() + p + 13);
  std::printf("  status route under wrk (1 thread, 16 connections, 20 s): %.0f requests/s (target >= 5000)\n", rps);
  if (rps == 0) std::printf("%s\n", wrk_out.c_str());
  double ratio = 0;
  const std::size_t n = std::min(base.size(), loaded.size());
  for (std::size_t i = 0; i < n; ++i) ratio += loaded[i] / base[i] / static_cast<double>(n);
  std::printf("  sweep pulse-pair rate with wrk vs without, per point:");
  for (std::size_t i = 0; i < n; ++i) std::printf(" %.1f/%.1f", loaded[i], base[i]);
  std::printf("\n  mean ratio %.4f (%.2f %% change; target within 2 %%)\n", ratio, (ratio - 1) * 100);
  return 0;
}
