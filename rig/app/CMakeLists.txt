# rigd: the rig daemon (sweeps on a real or simulated bench, results in SQLite).
rig_add_executable(rigd SOURCES rigd_main.cpp point_analysis.cpp run_store.cpp sim_launcher.cpp control_socket.cpp
  DEPS rig::devices rig::analysis rig::sweep rig::storage rig::timesync rig::version PkgConfig::SQLITE3)

rig_add_executable(rigctl SOURCES rigctl_main.cpp DEPS rig::transport nlohmann_json::nlohmann_json)
