# rig::http: rigd's HTTP(S) server (Beast lives in server.cpp only), its router, and a small
# blocking client (libcurl) for rigctl and the tests.
rig_add_library(http SOURCES src/router.cpp src/server.cpp src/client.cpp
  DEPS rig::core nlohmann_json::nlohmann_json Boost::headers PRIVATE_DEPS rig::log rig::version OpenSSL::SSL CURL::libcurl)
