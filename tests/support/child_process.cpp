#include "child_process.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>

namespace rig::test {

ChildProcess::ChildProcess(std::vector<std::string> args) {
  int p[2];
  if (::pipe(p) != 0) throw std::runtime_error("pipe failed");
  pid_ = ::fork();
  if (pid_ < 0) throw std::runtime_error("fork failed");
  if (pid_ == 0) {
    ::dup2(p[1], 1);
    ::dup2(p[1], 2);
    ::close(p[0]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(p[1]);
  out_ = p[0];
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
