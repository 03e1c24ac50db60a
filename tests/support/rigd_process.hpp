#pragma once
// Test support: rigd on the simulated bench as a child process, with its HTTP API on a free port
// (read from its "listening on" line, not guessed), calls to the API and to rigctl, and the
// simulator's control socket (from rigd's "control …" line) for injecting faults.

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "child_process.hpp"

namespace rig::test {

inline const std::string kSimToken = "sim-bench-token-not-secret";  // fixtures/bench-sim.json

struct ApiReply {
  int status = 0;
  nlohmann::json body;  ///< parsed JSON, or the raw text as a string
  std::string raw;
  std::map<std::string, std::string> headers;
};

class Rigd {
 public:
  /// Starts rigd with `args` after --bench fixtures/bench-sim.json (and --http 127.0.0.1:0), and
  /// waits for its API to listen. REQUIREs that it does.
  explicit Rigd(std::vector<std::string> args);
  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  /// The simulator's control socket.
  std::string sim_control() const;
  ApiReply api(const std::string& method, const std::string& target, const nlohmann::json& body = nullptr,
               bool auth = true) const;
  /// rigctl with --url and --token; returns (exit code, merged output).
  std::pair<int, std::string> rigctl(const std::string& args) const;
  bool read_until(const std::string& needle, double deadline_s = 60) { return proc_->read_until(needle, deadline_s); }
  /// Follows the event stream (replaying rigd's recent events first) until an event of `kind`
  /// whose data satisfies `pred` arrives; false at the deadline or if the stream ends.
  bool wait_event(const std::string& kind, const std::function<bool(const nlohmann::json& data)>& pred,
                  double deadline_s = 60) const;
  int wait(double deadline_s = 120) { return proc_->wait(deadline_s); }
  /// Reads rigd's output so far without waiting (ChildProcess::drain): call it regularly when
  /// rigd runs long without read_until or wait, or it blocks on a full pipe.
  void drain() { proc_->drain(); }
  const std::string& text() const { return proc_->text(); }
  int pid() const { return proc_->pid(); }

 private:
  std::unique_ptr<ChildProcess> proc_;
  int port_ = 0;
};

/// A fresh temporary database path.
std::string temp_db();

}  // namespace rig::test
