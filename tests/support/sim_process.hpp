#pragma once
// Test support: start rig-sim, wait for its READY line, stop it on scope exit; a raw serial
// client for its pseudo-terminals; a control-channel client. Every wait is for an event (a line,
// a reply, bytes) with a deadline that only bounds a failure; nothing sleeps to synchronise.

#include <chrono>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace rig::test {

class SimProcess {
 public:
  /// Starts `rig-sim --config <config> --seed <seed> --run-dir <fresh dir>` and waits for READY.
  /// Throws std::runtime_error with rig-sim's stderr if it exits or prints no READY in time.
  explicit SimProcess(const std::string& config, uint64_t seed = 1, std::vector<std::string> extra = {});
  ~SimProcess();
  SimProcess(const SimProcess&) = delete;

  const nlohmann::json& ready() const { return ready_; }
  std::string path(const std::string& key) const { return ready_.at(key).get<std::string>(); }
  int pid() const { return pid_; }
  /// Sends SIGTERM and waits; returns the exit status (or -signal).
  int stop();

 private:
  int pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1;
  nlohmann::json ready_;
  std::string dir_;
};

/// Raw 8N1 client on a serial device path (a pseudo-terminal here).
class SerialClient {
 public:
  explicit SerialClient(const std::string& path);
  ~SerialClient();
  void write(const std::string& bytes);
  /// Reads until `done(buffer)` is true or the deadline passes; returns everything read.
  std::string read_until(const std::function<bool(const std::string&)>& done,
                         std::chrono::milliseconds deadline = std::chrono::milliseconds(5000));
  /// Reads until a line containing `needle` has arrived (returns all bytes read).
  std::string read_line_with(const std::string& needle,
                             std::chrono::milliseconds deadline = std::chrono::milliseconds(5000));
  /// Bytes arriving within `window` (for checks that something does *not* arrive).
  std::string read_for(std::chrono::milliseconds window);
  /// Reads until the other end hangs up (returns true) or the deadline passes (false).
  bool wait_hangup(std::chrono::milliseconds deadline = std::chrono::milliseconds(5000));
  bool hung_up() const { return hung_up_; }

 private:
  int fd_ = -1;
  bool hung_up_ = false;
};

/// One request/reply on the simulator's control socket.
nlohmann::json control(const std::string& socket_path, const nlohmann::json& request);

}  // namespace rig::test
