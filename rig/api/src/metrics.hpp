#pragma once
// The Prometheus text exposition of rigd's counters and gauges (/metrics). I/O thread.

#include <string>

#include "rig/api/api.hpp"

namespace rig::api {

std::string metrics_text(const ApiContext& ctx);

}  // namespace rig::api
