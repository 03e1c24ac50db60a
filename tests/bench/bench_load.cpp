// The demo sweep on the simulated rig beside N = 0, 2, 4 busy loops at the same priority, with
// elevated scheduling (fifo, where permitted) and without (off): per run the points graded,
// invalid and failed, batrig and paper MSE per point, daemon overhead p50/p95, the I/O thread's
// worst stall, kit records lost (holes in the kit's timestamps) and the kit alignment's residual;
// then each loaded run against the N = 0 run of the same scheduling, as ratios.
//   bench_load [fifo|off ...]   (default: fifo off)
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <regex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"

namespace {

struct RunFigures {
  std::string sched;
  int loops = 0, exit_code = -1, graded = 0, invalid = 0, failed = 0;
  std::vector<double> batrig, paper, overhead_ms, stall_ms, kit_residual_ms;
  long lost = 0;
  std::vector<std::string> reasons;
};

double pct(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p * (v.size() - 1) + 0.5)))];
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / static_cast<double>(v.size());
}

std::vector<int> start_loops(int n) {
  std::vector<int> pids;
  for (int i = 0; i < n; ++i) {
    const int pid = ::fork();
    if (pid == 0) {
      for (;;) asm volatile("" ::: "memory");  // a busy loop the compiler keeps
    }
    pids.push_back(pid);
  }
  return pids;
}

void stop_loops(const std::vector<int>& pids) {
  for (int p : pids) ::kill(p, SIGKILL);
  for (int p : pids) ::waitpid(p, nullptr, 0);
}

// rigd --run demo.json; its console output.
std::string run_rigd(const std::string& sched, const std::string& db, int& exit_code) {
  const std::string src = RIG_SOURCE_DIR, bin = RIG_BIN_DIR;
  const std::string cmd = bin + "/rigd --bench " + src + "/fixtures/bench-sim.json --run " + src +
                          "/fixtures/sweeps/demo.json --db " + db + " --http 127.0.0.1:0 --sched " + sched + " 2>&1";
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) {
    std::perror("bench_load: popen");
    std::exit(2);
  }
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return out;
}

void read_store(const std::string& db_path, RunFigures& f) {
  auto db = rig::storage::Db::open(db_path, true);
  if (!db) return;
  auto& d = **db;
  for (const auto& r :
       rig::storage::query_rows(d, "SELECT id, status, COALESCE(reason,'') AS reason, host_timing_json FROM points")) {
    const std::string status = r["status"];
    f.graded += status == "done";
    f.invalid += status == "invalid";
    f.failed += status == "failed";
    if (status != "done" && !r["reason"].get<std::string>().empty())
      f.reasons.push_back(status + ": " + r["reason"].get<std::string>());
    if (r["host_timing_json"].is_string())
      f.stall_ms.push_back(
          nlohmann::json::parse(r["host_timing_json"].get<std::string>()).value("io_stall_max_ms", 0.0));
    static const std::regex lost(R"(evalkit: (\d+) records lost)");
    std::smatch m;
    const std::string reason = r["reason"];
    if (std::regex_search(reason, m, lost)) f.lost += std::stol(m[1]);
  }
  for (const auto& r : rig::storage::query_rows(
           d,
           "SELECT m.method, m.mse FROM metrics m JOIN points p ON p.id = m.point_id WHERE m.mse IS NOT NULL "
           "AND p.status = 'done' ORDER BY p.id")) {  // graded points only
    if (r["method"] == "batrig") f.batrig.push_back(r["mse"]);
    if (r["method"] == "paper") f.paper.push_back(r["mse"]);
  }
  for (const auto& r : rig::storage::query_rows(d, "SELECT residual_rms_s FROM alignment WHERE device = 'evalkit'"))
    f.kit_residual_ms.push_back(r["residual_rms_s"].get<double>() * 1e3);
}

std::string list(const std::vector<double>& v, const char* fmt) {
  std::string s;
  char b[32];
  for (double x : v) {
    std::snprintf(b, sizeof b, fmt, x);
    s += (s.empty() ? "" : " ") + std::string(b);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> scheds;
  for (int i = 1; i < argc; ++i) scheds.emplace_back(argv[i]);
  if (scheds.empty()) scheds = {"fifo", "off"};
  char t[] = "/tmp/batrig-bench-load-XXXXXX";
  const std::string dir = ::mkdtemp(t);
  std::vector<RunFigures> runs;
  for (const auto& sched : scheds) {
    for (int n : {0, 2, 4}) {
      RunFigures f;
      f.sched = sched;
      f.loops = n;
      const std::string db = dir + "/" + sched + "-" + std::to_string(n) + ".sqlite";
      const auto loops = start_loops(n);
      const std::string out = run_rigd(sched, db, f.exit_code);
      stop_loops(loops);
      static const std::regex overhead(R"(daemon overhead ([0-9.-]+) ms)");
      for (std::sregex_iterator it(out.begin(), out.end(), overhead), end; it != end; ++it)
        f.overhead_ms.push_back(std::stod((*it)[1]));
      static const std::regex got(R"(I/O thread scheduling: ([^\n]*))");
      std::smatch m;
      if (std::regex_search(out, m, got))
        std::printf("sched %s, %d loops: rigd's I/O thread got %s\n", sched.c_str(), n, m[1].str().c_str());
      read_store(db, f);
      runs.push_back(f);
      std::fflush(stdout);
    }
  }
  std::printf("\nThe demo sweep (4 points) on %ld cores beside N busy loops\n", ::sysconf(_SC_NPROCESSORS_ONLN));
  std::printf("%-5s %2s %4s %6s %7s %6s %5s %-27s %-27s %6s %6s %7s %9s\n", "sched", "N", "exit", "graded", "invalid",
              "failed", "lost", "batrig MSE per point", "paper MSE per point", "ovh50", "ovh95", "stall99",
              "kit res max");
  for (const auto& f : runs) {
    std::printf(
        "%-5s %2d %4d %6d %7d %6d %5ld %-27s %-27s %6.0f %6.0f %7.1f %9.3f\n", f.sched.c_str(), f.loops, f.exit_code,
        f.graded, f.invalid, f.failed, f.lost, list(f.batrig, "%.4f").c_str(), list(f.paper, "%.4f").c_str(),
        pct(f.overhead_ms, 0.5), pct(f.overhead_ms, 0.95), pct(f.stall_ms, 0.99),
        f.kit_residual_ms.empty() ? NAN : *std::max_element(f.kit_residual_ms.begin(), f.kit_residual_ms.end()));
  }
  std::printf("\nRatios against N = 0 with the same scheduling (overhead p50, p95; I/O stall p99; mean batrig MSE)\n");
  for (const auto& f : runs) {
    if (f.loops == 0) continue;
    const auto base =
        std::find_if(runs.begin(), runs.end(), [&](const RunFigures& b) { return b.sched == f.sched && b.loops == 0; });
    std::printf("  %-5s N=%d: overhead x%.2f / x%.2f, stall x%.2f, batrig MSE x%.2f\n", f.sched.c_str(), f.loops,
                pct(f.overhead_ms, 0.5) / pct(base->overhead_ms, 0.5),
                pct(f.overhead_ms, 0.95) / pct(base->overhead_ms, 0.95),
                pct(f.stall_ms, 0.99) / pct(base->stall_ms, 0.99), mean(f.batrig) / mean(base->batrig));
  }
  for (const auto& f : runs)
    for (const auto& r : f.reasons) std::printf("  %s N=%d %s\n", f.sched.c_str(), f.loops, r.c_str());
  return 0;
}
