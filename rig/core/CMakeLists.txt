rig_add_library(core SOURCES src/core.cpp src/spawn.cpp)
