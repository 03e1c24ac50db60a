# rig::sweep: bench configuration, sweep files, planning (validation, ordering, dry run).
rig_add_library(sweep SOURCES src/bench.cpp src/sweep.cpp
  DEPS rig::transport rig::protocols nlohmann_json::nlohmann_json)
