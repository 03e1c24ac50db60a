rig_add_executable(rig-synth SOURCES synth_main.cpp DEPS rig::sim_acoustics)
target_compile_definitions(rig-synth PRIVATE RIG_FIXTURES_DIR="${PROJECT_SOURCE_DIR}/fixtures")
