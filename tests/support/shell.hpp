#pragma once
// Test support: a shell command's exit status and its merged stdout and stderr (popen).
#include <sys/wait.h>

#include <cstdio>
#include <string>
#include <utility>

namespace rig::test {

inline std::pair<int, std::string> sh(const std::string& cmd) {
  std::string out;
  FILE* f = ::popen((cmd + " 2>&1").c_str(), "r");
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) out += buf;
  const int st = ::pclose(f);
  return {WEXITSTATUS(st), out};
}

}  // namespace rig::test
