#pragma once
// Starts rig-sim for a simulated bench, waits for its READY line and stops it on destruction:
// rigd's way to "power on" the simulated rig. Blocking (start-up only).

#include <string>

#include <nlohmann/json.hpp>

#include "rig/core/result.hpp"

namespace rig::daemon {

class SimLauncher {
 public:
  ~SimLauncher();
  /// `binary`: path of rig-sim; `config`: its config file.
  Status start(const std::string& binary, const std::string& config, uint64_t seed, const std::string& run_dir);
  /// Uses a rig-sim that is already running (its ready.json); it is not stopped by us.
  Status attach(const std::string& ready_json);
  const nlohmann::json& ready() const { return ready_; }
  /// Resolves "sim:<key>" against READY; other strings are returned unchanged.
  Result<std::string> resolve(const std::string& spec) const;
  int pid() const { return pid_; }

 private:
  int pid_ = -1, out_ = -1;
  nlohmann::json ready_;
};

/// Simulated operator: performs a changeover through the simulator's control channel.
Status sim_control(const std::string& socket, const nlohmann::json& request);

}  // namespace rig::daemon
