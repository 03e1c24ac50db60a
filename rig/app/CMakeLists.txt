# rig::daemon: the daemon's core (drivers, sweeps, storage jobs, REST API); rigd and rigctl.
rig_add_library(daemon SOURCES daemon.cpp api.cpp api_queries.cpp point_analysis.cpp run_store.cpp sim_launcher.cpp
  DEPS rig::devices rig::analysis rig::sweep rig::storage rig::timesync rig::http rig::version
  PRIVATE_DEPS PkgConfig::SQLITE3)
target_include_directories(rig_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

rig_add_executable(rigd SOURCES rigd_main.cpp DEPS rig::daemon)
target_compile_definitions(rigd PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

rig_add_executable(rigctl SOURCES rigctl_main.cpp DEPS rig::http rig::transport nlohmann_json::nlohmann_json)
