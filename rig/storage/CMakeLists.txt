# rig::storage: SQLite results (WAL, one writer thread, versioned schema).
rig_add_library(storage SOURCES src/store.cpp src/schema.cpp src/reader_pool.cpp DEPS rig::core PRIVATE_DEPS PkgConfig::SQLITE3)
