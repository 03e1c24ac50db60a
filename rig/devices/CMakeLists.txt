# rig::devices: the device drivers (real devices and rig-sim alike), their request queue and the
# CRTP link seam.
rig_add_library(devices
  SOURCES src/grbl_linear_stage.cpp src/grbl_stage_resync.cpp src/redswallow_kit.cpp src/natnet_mocap_source.cpp src/crtp_drone.cpp
          src/udp_crtp_link.cpp
  DEPS rig::transport rig::protocols rig::core)
