#pragma once
// Device lifecycle and health as the REST API and the sweep runner see them
// (docs/architecture.md §1.4). Values only; owned by each driver on the I/O thread.

#include <string>

namespace rig {

enum class Lifecycle { kUnconfigured, kInactive, kActive, kFinalized };
enum class HealthLevel { kOk, kDegraded, kFaulted };

struct Health {
  HealthLevel level = HealthLevel::kOk;
  std::string reason;  ///< empty when ok
};

inline const char* to_string(Lifecycle l) {
  switch (l) {
    case Lifecycle::kUnconfigured:
      return "unconfigured";
    case Lifecycle::kInactive:
      return "inactive";
    case Lifecycle::kActive:
      return "active";
    case Lifecycle::kFinalized:
      return "finalized";
  }
  return "?";
}
inline const char* to_string(HealthLevel h) {
  switch (h) {
    case HealthLevel::kOk:
      return "ok";
    case HealthLevel::kDegraded:
      return "degraded";
    case HealthLevel::kFaulted:
      return "faulted";
  }
  return "?";
}

}  // namespace rig
