# rig::devices: the device drivers (real devices and rig-sim alike), their request queue and the
# CRTP link seam.
rig_add_library(devices
  SOURCES src/grbl_linear_stage.cpp src/grbl_stage_resync.cpp src/redswallow_kit.cpp src/natnet_mocap_source.cpp src/crtp_drone.cpp
          src/udp_crtp_link.cpp src/crtp_links.cpp src/crazyradio_link.cpp src/simulated_dongle.cpp src/libusb_dongle.cpp
  DEPS rig::transport rig::protocols rig::core
  PRIVATE_DEPS PkgConfig::LIBUSB)  # libusb-1.0 for the Crazyradio (Debian: libusb-1.0-0-dev)
