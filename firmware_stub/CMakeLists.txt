add_subdirectory(evalkit)
add_subdirectory(acoustics)
add_subdirectory(world)
add_subdirectory(runtime)
add_subdirectory(devices)
add_subdirectory(tools)

# rig-sim: the whole simulated rig in one process.
rig_add_executable(rig-sim SOURCES sim_main.cpp control/control_server.cpp DEPS rig::sim_devices rig::log)
target_include_directories(rig-sim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
