#include "child_process.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>

#include "rig/core/spawn.hpp"

namespace rig::test {

ChildProcess::ChildProcess(std::vector<std::string> args) {
  auto child = spawn(args, ChildStderr::kMerge);
  if (!child) throw std::runtime_error(child.error().message);
  pid_ = child->pid;
  out_ = child->out;
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  ::close(out_);
}

bool ChildProcess::read_until(const std::string& needle, double deadline_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                          std::chrono::duration<double>(deadline_s));
  char buf[4096];
  while (text_.find(needle) == std::string::npos) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd f{out_, POLLIN, 0};
    if (::poll(&f, 1, static_cast<int>(left.count())) <= 0) continue;
    const ssize_t n = ::read(out_, buf, sizeof buf);
    if (n <= 0) break;  // the process closed its output (it ended)
    text_.append(buf, static_cast<std::size_t>(n));
  }
  return text_.find(needle) != std::string::npos;
}

void ChildProcess::drain() {
  char buf[4096];
  for (;;) {
    pollfd f{out_, POLLIN, 0};
    if (::poll(&f, 1, 0) <= 0) return;
    const ssize_t n = ::read(out_, buf, sizeof buf);
    if (n <= 0) return;
    text_.append(buf, static_cast<std::size_t>(n));
  }
}

int ChildProcess::wait(double deadline_s) {
  read_until(std::string("\x01never\x01"), deadline_s);
  int st = 0;
  if (::waitpid(pid_, &st, WNOHANG) == 0) {  // still running at the deadline: a hang, end it
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &st, 0);
  }
  pid_ = -1;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace rig::test
