#pragma once
// Starts rig-sim for a simulated bench, waits for its READY line and stops it on destruction:
// rigd's way to "power on" the simulated rig. Blocking (start-up only).

#include <string>

#include <nlohmann/json.hpp>

#include "rig/core/result.hpp"
#include "rig/core/scheduling.hpp"

namespace rig::daemon {

class SimLauncher {
 public:
  ~SimLauncher();
  /// `binary`: path of rig-sim; `config`: its config file; `sched`: its --sched (rigd's own).
  Status start(const std::string& binary, const std::string& config, uint64_t seed, const std::string& run_dir,
               const SchedRequest& sched);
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

/// One request on the simulator's control channel; its reply object, or an error naming why.
/// Blocking: call it off the I/O thread.
Result<nlohmann::json> sim_query(const std::string& socket, const nlohmann::json& request);
/// Simulated operator: performs a changeover through the simulator's control channel.
Status sim_control(const std::string& socket, const nlohmann::json& request);

}  // namespace rig::daemon
