# rig::transport: serial links on the io_context and USB port discovery.
rig_add_library(transport SOURCES src/serial_stream.cpp src/port_discovery.cpp
  DEPS rig::core rig::log Boost::headers PRIVATE_DEPS PkgConfig::SERIALPORT)
