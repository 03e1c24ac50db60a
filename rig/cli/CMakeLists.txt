# rigctl: the REST API from a shell or a nightly job.
rig_add_executable(rigctl SOURCES rigctl_main.cpp DEPS rig::http rig::transport rig::devices rig::version nlohmann_json::nlohmann_json CLI11::CLI11)
