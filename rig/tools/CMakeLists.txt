rig_add_executable(rig-estimate SOURCES estimate_main.cpp DEPS rig::analysis)
