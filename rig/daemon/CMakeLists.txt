# rig::daemon: the daemon's parts (device set, sweep runner, manual control, event bus, console
# reporter, event log, systemd notification) behind a small facade, and the rig-sim launcher; rigd.
rig_add_library(daemon
  SOURCES src/event_bus.cpp src/device_set.cpp src/sweep_runner.cpp src/sweep_point.cpp src/manual_control.cpp src/console_reporter.cpp src/loop_monitor.cpp
          src/daemon.cpp src/sim_launcher.cpp src/event_log.cpp src/service_notify.cpp src/bench_check.cpp
  DEPS rig::devices rig::analysis rig::calibration rig::sweep rig::storage rig::timesync rig::version rig::log
  PRIVATE_DEPS PkgConfig::SYSTEMD)

rig_add_executable(rigd SOURCES rigd_main.cpp DEPS rig::daemon rig::api rig::log CLI11::CLI11)
# The build tree's rigd serves the page from the source tree; an installed one never does.
target_compile_definitions(rigd PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RIG_BUILD_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
