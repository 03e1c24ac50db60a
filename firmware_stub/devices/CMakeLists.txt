# Simulated devices behind their real wire protocols.
rig_add_library(sim_devices
  SOURCES src/iq_worker.cpp src/evalkit_device.cpp src/grbl_device.cpp src/grbl_commands.cpp src/natnet_device.cpp src/crazyflie_device.cpp src/crazyflie_params.cpp src/crazyflie_commander.cpp src/crazyflie_memory.cpp src/crazyflie_links.cpp
  DEPS rig::core rig::sim_world rig::sim_runtime rig::protocols rig::kitfw rig::version Boost::headers)
