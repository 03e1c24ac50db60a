cmake_minimum_required(VERSION 3.25)
project(batrig VERSION 0.1.0 DESCRIPTION "HIL test rig for ultrasonic ego-velocity sensing"
        LANGUAGES CXX C)  # C: the eval-kit firmware (firmware_stub/evalkit)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(RIG_WERROR "Treat warnings as errors (on in scripts/build and CI)" OFF)
option(RIG_BUILD_TESTS "Build the Catch2 tests and benchmarks" ON)
# Sanitizer builds (scripts/test --asan / --tsan, each in its own build directory):
# "address" is AddressSanitizer with UndefinedBehaviorSanitizer, "thread" ThreadSanitizer.
set(RIG_SANITIZE "" CACHE STRING "Sanitizers to build with: empty, address (ASan+UBSan) or thread (TSan)")
set_property(CACHE RIG_SANITIZE PROPERTY STRINGS "" address thread)
# libFuzzer harnesses (scripts/fuzz): needs clang; every target gets ASan+UBSan and the fuzzer's
# coverage instrumentation, and tests/fuzz builds a fuzz_<name> binary per harness.
option(RIG_FUZZ "Build the libFuzzer harnesses (clang)" OFF)
if(RIG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RIG_FUZZ needs clang (CC=clang-14 CXX=clang++-14); this is ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # -fno-sanitize=function: clang 14's function sanitizer cannot compile coroutines ("Cannot
  # represent a difference across sections"); rigd's drivers are coroutines.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-sanitize=function -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(RIG_SANITIZE STREQUAL "address")
  # Every UBSan finding aborts (a report the test would not notice is a finding lost).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(RIG_SANITIZE STREQUAL "thread")
  # Asio's fenced blocks are standalone fences, which ThreadSanitizer does not model (GCC warns,
  # -Wtsan); the scheduler's mutexes, which it does model, are what order the handlers.
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_compile_definitions(BOOST_ASIO_DISABLE_FENCED_BLOCK)
  add_link_options(-fsanitize=thread)
elseif(NOT RIG_SANITIZE STREQUAL "")
  message(FATAL_ERROR "RIG_SANITIZE must be empty, address or thread, not '${RIG_SANITIZE}'")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Every dependency comes from a Debian package (scripts/setup installs them); nothing downloads.
find_package(nlohmann_json 3.11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Boost 1.81 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SERIALPORT REQUIRED IMPORTED_TARGET libserialport)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)  # sd_notify, the journal sink
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)    # the Crazyradio dongle
find_package(OpenSSL 3 REQUIRED)                                 # HTTPS in rigd (Beast's ssl_stream)
find_package(CURL REQUIRED)                                      # rigctl's and the tests' HTTP client
find_package(CLI11 2.1 REQUIRED)                                 # rigd's and rigctl's options
find_package(date REQUIRED)                                      # time zones for job schedules

# Warning set shared by every target.
add_library(rig_warnings INTERFACE)
target_compile_options(rig_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual -Wcast-align
  -Wimplicit-fallthrough $<$<BOOL:${RIG_WERROR}>:-Werror>
  # GCC 12 reports false -Wrestrict and -Wmaybe-uninitialized positives inside libstdc++'s
  # std::string and std::variant at -O3 (GCC PR 105329, 105562).
  $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict -Wno-maybe-uninitialized>)
add_library(rig::warnings ALIAS rig_warnings)

# rig_add_library(<name> SOURCES ... DEPS ...): static library rig_<name>, alias rig::<name>,
# public headers under <dir>/include.
function(rig_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(rig_${name} STATIC ${ARG_SOURCES})
  add_library(rig::${name} ALIAS rig_${name})
  target_include_directories(rig_${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(rig_${name} PUBLIC ${ARG_DEPS} PRIVATE rig::warnings ${ARG_PRIVATE_DEPS})
endfunction()

function(rig_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE rig::warnings ${ARG_DEPS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endfunction()

configure_file(rig/version.hpp.in ${PROJECT_BINARY_DIR}/generated/rig/version.hpp @ONLY)
add_library(rig_version INTERFACE)
target_include_directories(rig_version INTERFACE ${PROJECT_BINARY_DIR}/generated)
add_library(rig::version ALIAS rig_version)

add_subdirectory(protocols)
add_subdirectory(firmware_stub)
add_subdirectory(rig)

if(RIG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
