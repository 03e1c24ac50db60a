// rig::log: level specs (errors name the bad part), per-logger levels, the file sink, hex tracing.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rig/log/log.hpp"

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE("a level spec names the bad level or logger") {
  CHECK(rig::log::check_levels("info"));
  CHECK(rig::log::check_levels("warn,kit=trace,stand=debug"));
  const auto bad_level = rig::log::check_levels("info,kit=verbose");
  REQUIRE_FALSE(bad_level);
  CHECK_THAT(bad_level.error().message, Catch::Contains("'verbose' is not a log level"));
  const auto bad_name = rig::log::check_levels("info,kitt=trace");
  REQUIRE_FALSE(bad_name);
  CHECK_THAT(bad_name.error().message, Catch::Contains("no logger 'kitt'"));
}

TEST_CASE("hex shows bytes and says how many were cut") {
  CHECK(rig::log::hex(std::string("\x00\xff\x41", 3)) == "00 ff 41");
  const std::string many(100, 'A');
  const std::string h = rig::log::hex(many, 4);
  CHECK(h == "41 41 41 41 … (100 bytes)");
}

TEST_CASE("the file sink gets each logger at its own level and device traffic in hex at trace") {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("test_log." + std::to_string(::getpid()))).string();
  rig::log::Options o;
  o.levels = "warn,kit=trace";
  o.file = path;
  o.target = rig::log::Target::kStderr;
  REQUIRE(rig::log::setup(o));
  CHECK(rig::log::describe() == "stderr, file " + path);
  rig::log::get("rigd")->info("below the level");
  rig::log::get("rigd")->warn("at the level");
  rig::log::trace_bytes(*rig::log::get("kit"), "tx", "!hello\n");
  rig::log::trace_bytes(*rig::log::get("stand"), "tx", "$$\n");  // stand is at warn: not traced
  rig::log::shutdown();                                          // flushes the queue into the file
  const std::string text = slurp(path);
  CHECK(text.find("below the level") == std::string::npos);
  CHECK_THAT(text, Catch::Contains("warning [rigd] at the level"));
  CHECK_THAT(text, Catch::Contains("trace [kit] tx 7 B: 21 68 65 6c 6c 6f 0a"));
  CHECK(text.find("24 24 0a") == std::string::npos);
  std::filesystem::remove(path);
}

TEST_CASE("a log file that cannot be opened is an error naming it") {
  // Its directory is a regular file: no one (root included) can make the log there.
  const std::string file =
      (std::filesystem::temp_directory_path() / ("test_log.f." + std::to_string(::getpid()))).string();
  std::ofstream(file) << "x";
  rig::log::Options o;
  o.file = file + "/rigd.log";
  const auto s = rig::log::setup(o);
  REQUIRE_FALSE(s);
  CHECK_THAT(s.error().message, Catch::Contains(o.file));
  std::filesystem::remove(file);
}

TEST_CASE("without a level spec SPDLOG_LEVEL sets the levels") {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("test_log.env." + std::to_string(::getpid()))).string();
  ::setenv("SPDLOG_LEVEL", "error,kit=info", 1);
  rig::log::Options o;
  o.file = path;
  o.target = rig::log::Target::kStderr;
  REQUIRE(rig::log::setup(o));
  ::unsetenv("SPDLOG_LEVEL");
  rig::log::get("rigd")->warn("a warning below error");
  rig::log::get("rigd")->error("an error");
  rig::log::get("kit")->info("kit at info");
  rig::log::shutdown();
  const std::string text = slurp(path);
  CHECK(text.find("a warning below error") == std::string::npos);
  CHECK_THAT(text, Catch::Contains("an error") && Catch::Contains("kit at info"));
  std::filesystem::remove(path);
}
