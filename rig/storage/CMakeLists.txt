# rig::storage: SQLite results (WAL, one writer thread, versioned schema, one statement type) and
# the rows of a run (RunWriter, which owns the open point's transaction).
rig_add_library(storage SOURCES src/store.cpp src/statement.cpp src/schema.cpp src/reader_pool.cpp src/run_writer.cpp
  DEPS rig::core rig::analysis rig::sweep nlohmann_json::nlohmann_json PRIVATE_DEPS PkgConfig::SQLITE3)
