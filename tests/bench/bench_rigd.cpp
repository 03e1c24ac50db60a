// rigd on the simulated rig with mocap at 360 Hz: the pulse-pair rate at 0.3, 0.56 and 1.0 m
// against the lower of the physical limit (the kit's minimum trigger gap for a record that just
// holds the echo: 2h/c + tail + kit overhead, per record) and the link's limit (921600 baud over
// two binary records), the daemon's overhead per point beyond motion and settling, rigd's CPU
// (% of one core over the run) and peak RSS, and the writer's largest queue. Targets (issue 4):
// ≥ 95 % of the limit, ≤ 50 ms overhead, ≤ 10 % CPU, ≤ 100 MB, the writer never falls behind.
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "proc_stats.hpp"

int main() {
  const std::string src = RIG_SOURCE_DIR, bin = RIG_BIN_DIR;
  char t[] = "/tmp/batrig-bench-rigd-XXXXXX";
  const std::string dir = ::mkdtemp(t);
  nlohmann::json sim;
  std::ifstream(src + "/fixtures/sim.json") >> sim;
  sim["natnet"]["rate_hz"] = 360;
  sim["world"]["surfaces_dir"] = src + "/fixtures/surfaces";
  std::ofstream(dir + "/sim.json") << sim.dump(2);
  nlohmann::json bench;
  std::ifstream(src + "/fixtures/bench-sim.json") >> bench;
  bench["sim_config"] = "sim.json";
  std::ofstream(dir + "/bench.json") << bench.dump(2);
  const nlohmann::json sweep = {
      {"name", "bench-rates"},
      {"points",
       {{{"surface", "table"}, {"height_m", 0.30}, {"speed_mps", 0.6}, {"thrust", 0.6}},
        {{"surface", "table"}, {"height_m", 0.56}, {"speed_mps", 0.6}, {"thrust", 0.6}},
        {{"surface", "table"}, {"height_m", 1.00}, {"speed_mps", 0.6}, {"thrust", 0.6}}}},
      {"profile", {{"x_from_mm", -600}, {"x_to_mm", -200}, {"legs", 4}, {"settle_s", 0.5}, {"static_s", 1.0}}},
      {"pulses", {{"odr_div", 0}, {"count", 64}, {"mode", "binary"}}},
      {"on_fault", "abort"},
      {"changeover_estimate_s", 1}};
  std::ofstream(dir + "/sweep.json") << sweep.dump(2);

  int p[2];
  if (::pipe(p) != 0) return 1;
  const int pid = ::fork();
  if (pid == 0) {
    ::dup2(p[1], 1);
    ::dup2(p[1], 2);
    ::execl((bin + "/rigd").c_str(), "rigd", "--bench", (dir + "/bench.json").c_str(), "--run",
            (dir + "/sweep.json").c_str(), "--db", (dir + "/b.sqlite").c_str(), "--http", "127.0.0.1:0", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(p[1]);
  std::string out;
  long peak = 0;
  const auto start = std::chrono::steady_clock::now();
  char buf[4096];
  while (true) {
    pollfd f{p[0], POLLIN, 0};
    if (::poll(&f, 1, 250) > 0) {
      const ssize_t n = ::read(p[0], buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    peak = std::max(peak, rig::test::rss_kb(pid));
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // CPU of the whole run (rigd only; rig-sim is its child but is not waited for by us).
  int status = 0;
  rusage ru{};
  ::wait4(pid, &status, 0, &ru);
  const double cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                     static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
  std::printf("rigd on the simulated rig, mocap 360 Hz, binary kit records of 64 samples\n");
  std::regex timing(
      R"(timing: ([0-9.]+) pairs/s \(kit min gap ([0-9]+) us\), daemon overhead ([0-9-]+) ms, writer queue max ([0-9]+))");
  std::regex point(R"(point \d+/\d+ \(#\d+\): table, ([0-9.]+) m)");
  std::vector<double> heights;
  for (std::sregex_iterator it(out.begin(), out.end(), point), end; it != end; ++it)
    heights.push_back(std::stod((*it)[1]));
  std::size_t k = 0;
  const double link_limit = 92160.0 / (2 * (8 + 24 + 4 * 64));
  for (std::sregex_iterator it(out.begin(), out.end(), timing), end; it != end; ++it, ++k) {
    const double rate = std::stod((*it)[1]), gap = std::stod((*it)[2]);
    const double phys = 1e6 / (2 * gap), limit = std::min(phys, link_limit);
    std::printf(
        "  h %.2f m: %6.1f pairs/s; physical limit %6.1f, link limit %6.1f -> %5.1f %% of the lower; "
        "daemon overhead %s ms; writer queue max %s\n",
        k < heights.size() ? heights[k] : 0.0, rate, phys, link_limit, 100 * rate / limit, (*it)[3].str().c_str(),
        (*it)[4].str().c_str());
  }
  std::printf("  rigd: %.1f %% of one core over %.0f s (%.1f s CPU), peak RSS %.1f MB, exit %d\n", 100 * cpu / wall,
              wall, cpu, static_cast<double>(peak) / 1024, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
  return 0;
}
