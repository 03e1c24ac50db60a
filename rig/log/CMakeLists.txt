# rig::log: spdlog set up once for rigd (levels, stderr or the journal, a rotating file), named
# loggers per concern, hex tracing of device traffic.
rig_add_library(log SOURCES src/log.cpp DEPS spdlog::spdlog rig::core PRIVATE_DEPS PkgConfig::SYSTEMD)
