# rig::http: rigd's HTTP server (Beast lives in server.cpp only), its router, and a small
# blocking client for rigctl and the tests.
rig_add_library(http SOURCES src/router.cpp src/server.cpp src/client.cpp
  DEPS rig::core nlohmann_json::nlohmann_json Boost::headers)
