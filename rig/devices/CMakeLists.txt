# rig::devices: role interfaces and their drivers (real devices and rig-sim alike).
rig_add_library(devices SOURCES src/grbl_linear_stage.cpp src/redswallow_kit.cpp src/natnet_mocap_source.cpp src/crtp_drone.cpp DEPS rig::transport rig::protocols rig::core)
