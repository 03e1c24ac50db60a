# Benchmarks: executables that print measured figures (scripts/bench runs them). Only the
# calibration check below runs under ctest: it asserts accuracy on fixed seeds, never timing.
function(rig_add_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE rig::warnings rig::sim_acoustics rig::analysis)
  target_compile_definitions(${name} PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()

rig_add_bench(bench_paper_table)
rig_add_bench(bench_estimator)
rig_add_bench(bench_signal_model)

add_test(NAME calibration.paper_table COMMAND bench_paper_table --check)
set_tests_properties(calibration.paper_table PROPERTIES TIMEOUT 300 LABELS "calibration")

add_executable(bench_sim_load bench_sim_load.cpp)
target_link_libraries(bench_sim_load PRIVATE rig::warnings rig_test_sim)
target_include_directories(bench_sim_load PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(bench_sim_load PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(bench_sim_load PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
add_dependencies(bench_sim_load rig-sim)

add_executable(bench_rigd bench_rigd.cpp)
target_link_libraries(bench_rigd PRIVATE rig::warnings nlohmann_json::nlohmann_json)
target_include_directories(bench_rigd PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(bench_rigd PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
set_target_properties(bench_rigd PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
add_dependencies(bench_rigd rigd rig-sim)

add_executable(bench_estop bench_estop.cpp)
target_link_libraries(bench_estop PRIVATE rig::warnings rig_test_sim)
target_include_directories(bench_estop PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(bench_estop PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
set_target_properties(bench_estop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
add_dependencies(bench_estop rigd rig-sim)

add_executable(bench_api bench_api.cpp)
target_link_libraries(bench_api PRIVATE rig::warnings rig_test_sim rig::http rig::storage PkgConfig::SQLITE3)
target_include_directories(bench_api PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
set_target_properties(bench_api PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
add_dependencies(bench_api rigd rig-sim)

add_executable(bench_load bench_load.cpp)
target_link_libraries(bench_load PRIVATE rig::warnings rig::storage nlohmann_json::nlohmann_json)
target_compile_definitions(bench_load PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
set_target_properties(bench_load PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
add_dependencies(bench_load rigd rig-sim)
