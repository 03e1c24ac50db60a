#include "rig/core/process_stats.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace rig {
namespace {

// Field 22 of /proc/self/stat (starttime, clock ticks after boot) plus btime from /proc/stat.
double start_time_s() {
  std::ifstream stat("/proc/self/stat");
  std::string s((std::istreambuf_iterator<char>(stat)), {});
  const auto close = s.rfind(')');  // the command name may hold spaces
  if (close == std::string::npos) return 0;
  std::istringstream rest(s.substr(close + 2));
  std::string field;
  unsigned long long ticks = 0;
  for (int i = 3; i <= 22 && rest >> field; ++i)
    if (i == 22) ticks = std::stoull(field);
  std::ifstream sys("/proc/stat");
  std::string line;
  double btime = 0;
  while (std::getline(sys, line))
    if (line.rfind("btime ", 0) == 0) btime = std::stod(line.substr(6));
  const long hz = sysconf(_SC_CLK_TCK);
  return hz > 0 ? btime + static_cast<double>(ticks) / static_cast<double>(hz) : 0;
}

}  // namespace

ProcessStats process_stats() {
  ProcessStats p;
  rusage ru{};
  if (getrusage(RUSAGE_SELF, &ru) == 0) {
    p.cpu_seconds = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                    static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
  }
  std::ifstream statm("/proc/self/statm");
  uint64_t size_pages = 0, rss_pages = 0;
  if (statm >> size_pages >> rss_pages) {
    const auto page = static_cast<uint64_t>(sysconf(_SC_PAGESIZE));
    p.virtual_bytes = size_pages * page;
    p.resident_bytes = rss_pages * page;
  }
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator("/proc/self/fd", ec); !ec && it != std::filesystem::end(it);
       it.increment(ec))
    ++p.open_fds;
  rlimit rl{};
  if (getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY) p.max_fds = rl.rlim_cur;
  static const double started = start_time_s();  // fixed for the life of the process
  p.start_time_s = started;
  return p;
}

}  // namespace rig
