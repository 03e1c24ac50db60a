find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Catch2's main, compiled once for all test executables.
add_library(rig_test_main STATIC support/catch_main.cpp)
target_link_libraries(rig_test_main PUBLIC Catch2::Catch2)

# The executables scripts/test --tsan builds and runs under ThreadSanitizer (labels *_tsan): the
# storage writer and readers, the HTTP server, the job runner and webhooks, rig-sim's IQ worker
# (through the kit tests), rigd end to end with its reader pool.
set(RIG_TSAN_TESTS test_storage test_http test_job_runner test_webhook test_sim_evalkit test_sim_physics test_api
    test_rigd test_rigd_busy_host)

# rig_add_test(<name> SOURCES ... LIBS ... [LABELS ...] [TIMEOUT s]): a Catch2 executable whose
# cases are discovered by ctest; each case times out after TIMEOUT s (default 60).
function(rig_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 60)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE rig_test_main rig::warnings ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  target_compile_definitions(${name} PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             RIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  # One label per test (catch_discover_tests cannot pass a list): "unit_tsan" and
  # "integration_tsan" still match ctest -L unit / -L integration, and -L tsan picks them.
  if(name IN_LIST RIG_TSAN_TESTS)
    set(ARG_LABELS "${ARG_LABELS}_tsan")
  endif()
  # --warn NoTests: a ctest entry whose filter matches no test case fails instead of passing
  # silently (a ';' in a test name once split four cases into filters that ran nothing).
  catch_discover_tests(${name} EXTRA_ARGS --warn NoTests PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()

rig_add_test(test_redswallow SOURCES unit/test_redswallow.cpp LIBS rig::protocols)
rig_add_test(test_evalkit_codec SOURCES unit/test_evalkit_codec.cpp LIBS rig::protocols)
rig_add_test(test_grbl_codec SOURCES unit/test_grbl_codec.cpp LIBS rig::protocols)
rig_add_test(test_crtp_codec SOURCES unit/test_crtp_codec.cpp LIBS rig::protocols)
rig_add_test(test_crazyradio_codec SOURCES unit/test_crazyradio_codec.cpp LIBS rig::protocols)
rig_add_test(test_kit_firmware SOURCES unit/test_kit_firmware.cpp LIBS rig::kitfw rig::protocols)
target_include_directories(test_kit_firmware PRIVATE ${PROJECT_SOURCE_DIR}/firmware_stub/evalkit/src)
rig_add_test(test_natnet_codec SOURCES unit/test_natnet_codec.cpp LIBS rig::protocols)
rig_add_test(test_physics SOURCES unit/test_physics.cpp LIBS rig::sim_acoustics rig::analysis)
rig_add_test(test_estimator SOURCES unit/test_estimator.cpp LIBS rig::sim_acoustics rig::analysis)
rig_add_test(test_scoring SOURCES unit/test_scoring.cpp LIBS rig::analysis)
rig_add_test(test_scenario SOURCES unit/test_scenario.cpp LIBS rig::sim_acoustics rig::analysis)
rig_add_test(test_world SOURCES unit/test_world.cpp LIBS rig::sim_world)
rig_add_test(test_storage SOURCES unit/test_storage.cpp LIBS rig::storage)
rig_add_test(test_timesync SOURCES unit/test_timesync.cpp LIBS rig::timesync)
rig_add_test(test_scheduling SOURCES unit/test_scheduling.cpp LIBS rig::core)
rig_add_test(test_sweep SOURCES unit/test_sweep.cpp LIBS rig::sweep)
rig_add_test(test_http SOURCES unit/test_http.cpp LIBS rig::api)
rig_add_test(test_log SOURCES unit/test_log.cpp LIBS rig::log)
rig_add_test(test_cron SOURCES unit/test_cron.cpp LIBS rig::jobs)
rig_add_test(test_planner SOURCES unit/test_planner.cpp LIBS rig::jobs)
rig_add_test(test_webhook SOURCES unit/test_webhook.cpp LIBS rig::jobs)
rig_add_test(test_job_runner SOURCES unit/test_job_runner.cpp LIBS rig::jobs)
rig_add_test(test_calibration SOURCES unit/test_calibration.cpp LIBS rig::calibration)
rig_add_test(test_recording_context SOURCES unit/test_recording_context.cpp LIBS rig::analysis)
rig_add_test(test_health SOURCES unit/test_health.cpp LIBS rig::health)
# The stand and kit drivers against scripted transcripts: no rig-sim.
rig_add_test(test_driver_transcripts SOURCES unit/test_driver_transcripts.cpp support/scripted_stream.cpp
             LIBS rig::devices)

# Integration: rig-sim as a process, devices over their real transports.
add_library(rig_test_sim STATIC support/sim_process.cpp support/child_process.cpp support/rigd_process.cpp)
target_link_libraries(rig_test_sim PUBLIC nlohmann_json::nlohmann_json PRIVATE rig::warnings rig::http rig::core)
target_compile_definitions(rig_test_sim PRIVATE RIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin"
                                                RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
function(rig_add_integration_test name)
  rig_add_test(${name} ${ARGN} LABELS integration)
  target_link_libraries(${name} PRIVATE rig_test_sim)
  add_dependencies(${name} rig-sim)
endfunction()
rig_add_integration_test(test_sim_evalkit SOURCES integration/test_sim_evalkit.cpp LIBS rig::protocols)
rig_add_integration_test(test_sim_stand SOURCES integration/test_sim_stand.cpp LIBS rig::protocols)
rig_add_integration_test(test_sim_natnet SOURCES integration/test_sim_natnet.cpp)
rig_add_integration_test(test_sim_crazyflie SOURCES integration/test_sim_crazyflie.cpp LIBS rig::protocols)
rig_add_integration_test(test_sim_lifecycle SOURCES integration/test_sim_lifecycle.cpp LIBS rig::protocols)
rig_add_integration_test(test_sim_faults SOURCES integration/test_sim_faults.cpp LIBS rig::protocols)
rig_add_integration_test(test_driver_grbl SOURCES integration/test_driver_grbl.cpp LIBS rig::devices)
rig_add_integration_test(test_driver_kit SOURCES integration/test_driver_kit.cpp LIBS rig::devices)
rig_add_integration_test(test_driver_udp SOURCES integration/test_driver_udp.cpp LIBS rig::devices)
rig_add_integration_test(test_driver_radio SOURCES integration/test_driver_radio.cpp LIBS rig::devices)
rig_add_integration_test(test_check_bench SOURCES integration/test_check_bench.cpp LIBS rig::protocols)
add_dependencies(test_check_bench rigd rig-sim)
rig_add_integration_test(test_rigd SOURCES integration/test_rigd.cpp LIBS rig::storage)
add_dependencies(test_rigd rigd)
rig_add_integration_test(test_rigd_control SOURCES integration/test_rigd_control.cpp LIBS rig::storage)
add_dependencies(test_rigd_control rigd rigctl)
rig_add_integration_test(test_rigd_busy_host SOURCES integration/test_rigd_busy_host.cpp LIBS rig::storage)
add_dependencies(test_rigd_busy_host rigd rig-sim)
rig_add_integration_test(test_api SOURCES integration/test_api.cpp LIBS rig::storage rig::http rig::version)
add_dependencies(test_api rigd rigctl)
rig_add_integration_test(test_rigd_jobs SOURCES integration/test_rigd_jobs.cpp LIBS rig::core TIMEOUT 240)
add_dependencies(test_rigd_jobs rigd rigctl)
rig_add_integration_test(test_rigd_calibration SOURCES integration/test_rigd_calibration.cpp TIMEOUT 400)
add_dependencies(test_rigd_calibration rigd rigctl)
rig_add_integration_test(test_rigd_health SOURCES integration/test_rigd_health.cpp TIMEOUT 900)
add_dependencies(test_rigd_health rigd rigctl)
rig_add_integration_test(test_api_fuzz SOURCES integration/test_api_fuzz.cpp TIMEOUT 300)
add_dependencies(test_api_fuzz rigd)
# Random command lines from each tool's own --help (docs/hardening.md §5): label cli, so the loaded
# stage (timing under load) leaves it out and the release and ASan stages run it.
rig_add_test(test_cli_fuzz SOURCES integration/test_cli_fuzz.cpp LABELS cli TIMEOUT 600)
target_link_libraries(test_cli_fuzz PRIVATE rig_test_sim)
add_dependencies(test_cli_fuzz rigd rigctl rig-sim rig-synth rig-estimate)
rig_add_integration_test(test_rigd_service SOURCES integration/test_rigd_service.cpp LIBS rig::http rig::protocols)
add_dependencies(test_rigd_service rigd rigctl)
# A million rows through rigd and parsed back: about 14 s here, several times that beside busy
# loops (late is fine, wrong is not).
rig_add_integration_test(test_export_stream SOURCES integration/test_export_stream.cpp
                         LIBS rig::api rig::http rig::storage TIMEOUT 300)
add_dependencies(test_export_stream rigd rigctl)
# The chaos soak (scripts/soak): its own label, so the other stages leave it to the soak stage.
rig_add_test(test_soak SOURCES soak/test_soak.cpp LIBS rig::storage LABELS soak TIMEOUT 7200)
target_link_libraries(test_soak PRIVATE rig_test_sim)
add_dependencies(test_soak rigd rig-sim)
rig_add_integration_test(test_sim_physics SOURCES integration/test_sim_physics.cpp LIBS rig::protocols rig::analysis)

# Command-line tools: error messages and exit codes, end to end through real files.
add_test(NAME cli.tools
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_tools.sh ${PROJECT_BINARY_DIR}/bin
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.tools PROPERTIES TIMEOUT 120 LABELS "cli")

# The web page in headless Chromium (Debian's chromium; playwright-core from web/node_modules,
# both installed by scripts/setup). Without node the test is still registered, and fails saying why.
find_program(NODE_PROGRAM node)
if(NODE_PROGRAM)
  add_test(NAME browser.dashboard
           COMMAND ${NODE_PROGRAM} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_dashboard.js ${PROJECT_BINARY_DIR}/bin
                   ${PROJECT_SOURCE_DIR})
else()
  add_test(NAME browser.dashboard COMMAND sh -c "echo 'node is not installed: run scripts/setup' >&2; exit 1")
endif()
set_tests_properties(browser.dashboard PROPERTIES TIMEOUT 500 LABELS "browser")

# Benchmarks' figures mean nothing in a sanitizer build: not built there.
if(RIG_SANITIZE STREQUAL "")
  add_subdirectory(bench)
endif()
add_subdirectory(fuzz)

# The .deb unpacked into a temporary root runs the demo and serves the page on its own.
add_test(NAME package.install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/test_install.sh ${PROJECT_BINARY_DIR})
set_tests_properties(package.install PROPERTIES TIMEOUT 300 LABELS "package")
# The systemd unit, udev rules, man pages and bash completion, checked in the source tree
# (systemd-analyze verify, groff, bash); skipped without systemd-analyze.
add_test(NAME package.service_files COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/test_service_files.sh
         ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(package.service_files PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60 LABELS "package")
