# rigd: the rig daemon (sweeps on a real or simulated bench, results in SQLite).
rig_add_executable(rigd SOURCES rigd_main.cpp point_analysis.cpp run_store.cpp sim_launcher.cpp
  DEPS rig::devices rig::analysis rig::sweep rig::storage rig::timesync rig::version PkgConfig::SQLITE3)
