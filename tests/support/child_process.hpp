#pragma once
// Test support: a child process (rigd, a tool) with stdout and stderr merged into one pipe that
// the test reads line-agnostically until some text appears. Waits are for that text or for the
// process to end; the deadline only bounds a failure. Killed (SIGKILL) and reaped on scope exit.

#include <string>
#include <vector>

namespace rig::test {

class ChildProcess {
 public:
  /// Starts argv[0] (a path) with the given arguments. Throws std::runtime_error if fork fails.
  explicit ChildProcess(std::vector<std::string> argv);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  /// Reads output until `needle` has appeared, the process closes its output, or `deadline_s`
  /// passes; returns whether the needle appeared.
  bool read_until(const std::string& needle, double deadline_s = 120);
  /// Reads what the process has written so far, without waiting: a long-running child whose
  /// output nobody reads blocks once the pipe is full.
  void drain();
  /// Reads everything until the process ends and reaps it: its exit code, or -1 if a signal
  /// ended it or it was still running at the deadline (then it is killed).
  int wait(double deadline_s = 120);
  /// Everything read so far.
  const std::string& text() const { return text_; }
  int pid() const { return pid_; }

 private:
  int pid_ = -1, out_ = -1;
  std::string text_;
};

}  // namespace rig::test
