# rig::calibration: calibration records derived from a calibration sweep's stored run (versioned,
# hashed, one active per bench), the values a later point applies, comparisons, and the service
# that derives and activates them inside rigd (docs/calibration.md).
find_package(OpenSSL REQUIRED)
rig_add_library(calibration SOURCES src/record.cpp src/store.cpp src/service.cpp
  DEPS rig::analysis rig::storage nlohmann_json::nlohmann_json Boost::headers PRIVATE_DEPS rig::log OpenSSL::Crypto)
