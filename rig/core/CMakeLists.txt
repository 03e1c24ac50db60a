# rig::core: errors as values, health, time, spawn; await.hpp needs Boost.Asio (headers only).
rig_add_library(core SOURCES src/core.cpp src/spawn.cpp DEPS Boost::headers)
