# rig::rescore: a stored run analysed again with another calibration, stored as a new analysis
# version beside the original (docs/calibration.md §6), and the service that does it inside rigd.
rig_add_library(rescore SOURCES src/load.cpp src/rescore.cpp src/versions.cpp src/service.cpp
  DEPS rig::analysis rig::calibration rig::storage nlohmann_json::nlohmann_json Boost::headers PRIVATE_DEPS rig::log)
