#pragma once
// A run as the sweep runner keeps it (I/O thread only), shared by its two source files.

#include <optional>
#include <set>
#include <string>
#include <vector>

#include "rig/daemon/sweep_runner.hpp"

namespace rig::daemon {

struct SweepRunner::Run {
  int64_t id = 0;
  sweep::Sweep sweep;
  sweep::Plan plan;
  SubmitOptions opt;
  std::set<int> done;
  std::size_t current = 0;
  int exit_code = 0;
  double started_s = 0;
  double ended_s = 0;  ///< steady seconds when finish() ended it; 0 while it runs
  std::vector<std::string> prompt;
  std::size_t points_done = 0, points_failed = 0, points_invalid = 0;
  std::optional<nlohmann::json> calibration;  ///< the record its points apply (none for a calibration sweep)
};

}  // namespace rig::daemon
