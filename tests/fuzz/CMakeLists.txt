# Fuzz harnesses (docs/hardening.md). Each harness_<name> source defines LLVMFuzzerTestOneInput.
# With RIG_FUZZ (clang, scripts/fuzz) each becomes a libFuzzer binary fuzz_<name>; in every build
# each is also linked with replay_main.cpp as fuzz_replay_<name>, which the tests run over the
# seed corpus (written by fuzz-seeds) and the saved crashes in regressions/<name>/.
set(RIG_FUZZ_HARNESSES grbl crtp evalkit natnet redswallow http config)
set(fuzz_libs_grbl rig::protocols)
set(fuzz_libs_crtp rig::protocols)
set(fuzz_libs_evalkit rig::protocols rig::kitfw)
set(fuzz_libs_natnet rig::protocols)
set(fuzz_libs_redswallow rig::protocols)
set(fuzz_libs_http rig::http Boost::headers)
set(fuzz_libs_config rig::sweep rig::jobs rig::sim_world rig::sim_acoustics rig::analysis)

add_executable(fuzz-seeds seeds_main.cpp)
target_link_libraries(fuzz-seeds PRIVATE rig::warnings rig::protocols rig::analysis nlohmann_json::nlohmann_json)
target_compile_definitions(fuzz-seeds PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(fuzz-seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

set(seeds ${PROJECT_BINARY_DIR}/fuzz-seeds)
add_test(NAME fuzz.seeds COMMAND fuzz-seeds ${seeds})
set_tests_properties(fuzz.seeds PROPERTIES FIXTURES_SETUP fuzz_seeds LABELS "unit")

# Boost 1.81's Beast asserts n >= 5 in parse_chunk_header where 3 bytes are a valid resume
# (boostorg/beast#2861, fixed upstream in 2024): the code after it handles the case, and a
# Release rigd has no asserts. The HTTP harness leaves Boost's asserts out so the fuzzer gets past it.
set(fuzz_defs_http BOOST_DISABLE_ASSERTS)

foreach(h IN LISTS RIG_FUZZ_HARNESSES)
  foreach(kind IN ITEMS replay fuzz)
    if(kind STREQUAL "fuzz" AND NOT RIG_FUZZ)
      continue()
    endif()
    set(t fuzz_${h})
    if(kind STREQUAL "replay")
      set(t fuzz_replay_${h})
      add_executable(${t} fuzz_${h}.cpp replay_main.cpp)
    else()
      add_executable(${t} fuzz_${h}.cpp)
      target_link_options(${t} PRIVATE -fsanitize=fuzzer)
    endif()
    target_link_libraries(${t} PRIVATE rig::warnings ${fuzz_libs_${h}})
    target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support
                               ${PROJECT_SOURCE_DIR}/firmware_stub/evalkit/src)
    target_compile_definitions(${t} PRIVATE RIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ${fuzz_defs_${h}})
    set_target_properties(${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  endforeach()
  add_test(NAME fuzz.replay.${h}
           COMMAND fuzz_replay_${h} ${seeds}/${h} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${h})
  set_tests_properties(fuzz.replay.${h} PROPERTIES FIXTURES_REQUIRED fuzz_seeds LABELS "unit" TIMEOUT 120)
endforeach()
