# rig::core: errors as values, health, time, spawn, a Unix-socket line request, elevated scheduling, process stats; await.hpp needs Boost.Asio (headers only).
rig_add_library(core SOURCES src/core.cpp src/spawn.cpp src/unix_request.cpp src/scheduling.cpp src/process_stats.cpp DEPS Boost::headers)
