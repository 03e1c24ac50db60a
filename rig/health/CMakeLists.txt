# rig::health: rig health from numeric drift: a job's run compared with its baseline as ratios with
# confidence intervals, good/degraded/quarantined with the metrics that moved, and the service that
# judges and refuses inside rigd (docs/health.md).
rig_add_library(health SOURCES src/judge.cpp src/samples.cpp src/state.cpp src/service.cpp
  DEPS rig::storage nlohmann_json::nlohmann_json Boost::headers PRIVATE_DEPS rig::log)
