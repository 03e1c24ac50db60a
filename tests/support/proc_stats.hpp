#pragma once
// Benchmark support: a process's resident set from /proc (Linux).

#include <fstream>
#include <string>

namespace rig::test {

/// VmRSS of `pid` in kB; 0 if the process is gone.
inline long rss_kb(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return 0;
}

}  // namespace rig::test
