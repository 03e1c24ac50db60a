#include "rig/core/spawn.hpp"

#include <signal.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cstring>

namespace rig {

Result<Child> spawn(const std::vector<std::string>& args, ChildStderr stderr_mode, bool die_with_parent) {
  int out[2], err[2] = {-1, -1};
  if (::pipe(out) != 0) return Error{Errc::kPermanent, std::string("pipe: ") + std::strerror(errno)};
  if (stderr_mode == ChildStderr::kPipe && ::pipe(err) != 0) {
    ::close(out[0]);
    ::close(out[1]);
    return Error{Errc::kPermanent, std::string("pipe: ") + std::strerror(errno)};
  }
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const int pid = ::fork();
  if (pid < 0) return Error{Errc::kPermanent, std::string("fork: ") + std::strerror(errno)};
  if (pid == 0) {
    if (die_with_parent) ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    ::dup2(out[1], 1);
    if (stderr_mode == ChildStderr::kMerge) ::dup2(out[1], 2);
    if (stderr_mode == ChildStderr::kPipe) ::dup2(err[1], 2);
    ::close(out[0]);
    if (err[0] >= 0) ::close(err[0]);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(out[1]);
  if (err[1] >= 0) ::close(err[1]);
  return Child{pid, out[0], err[0]};
}

}  // namespace rig
