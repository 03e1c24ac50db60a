// rig-synth: writes a synthetic recording (Red Swallow log, ground-truth CSV, IMU CSV) from a
// scenario file and/or flags, using the simulator's IQ model. Exit 0 on success, 2 on bad input.

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>

#include "protocols/json_fields.hpp"
#include "sim/acoustics/scenario.hpp"

namespace {

const char* kUsage = R"(usage: rig-synth [--scenario FILE] [options] --out PREFIX

Writes PREFIX.rslog (Red Swallow log), PREFIX_truth.csv and PREFIX_imu.csv.
Options override the scenario file (or the built-in default scenario):
  --surface NAME|FILE   table, carpet, tile, foam, or a surface JSON file
  --height M            sensor height above the floor [m]
  --profile TYPE        back_and_forth | constant | static
  --speed MPS           profile speed [m/s] (constant: signed velocity)
  --x-min M --x-max M   back-and-forth end positions [m]
  --thrust F            motor command, fraction of full scale (0 = motors off)
  --temp C --humidity P air temperature [°C] and relative humidity [%]
  --duration S          recording length [s]
  --seed N              random seed (same seed, same recording)
  --schedule S          alternating | pairs
  --odr N               ODR divider 2, 4 or 8
  --samples N           IQ samples per record (<= 340)
  --clock MODE          shared | independent sensor clocks
  --fixtures DIR        fixtures directory (default: the source tree's)
)";

int fail(const std::string& msg) {
  std::cerr << "rig-synth: " << msg << "\n";
  return 2;
}

double to_number(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0') throw std::runtime_error("option " + flag + ": '" + v + "' is not a number");
  return d;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> opt;
  static const char* kFlags[] = {"--scenario", "--out",      "--surface", "--height",  "--profile",  "--speed",
                                 "--x-min",    "--x-max",    "--thrust",  "--temp",    "--humidity", "--duration",
                                 "--seed",     "--schedule", "--odr",     "--samples", "--clock",    "--fixtures"};
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    }
    bool known = false;
    for (const char* f : kFlags) known = known || a == f;
    if (!known) return fail("unknown option '" + a + "'\n" + kUsage);
    if (i + 1 >= argc) return fail("option " + a + " needs a value");
    opt[a] = argv[++i];
  }
  if (!opt.count("--out")) return fail(std::string("--out PREFIX is required\n") + kUsage);
  try {
    namespace fs = std::filesystem;
    const std::string fixtures = opt.count("--fixtures") ? opt["--fixtures"] : RIG_FIXTURES_DIR;
    nlohmann::json j;
    std::string origin = "built-in default scenario", base = fixtures + "/scenarios";
    if (opt.count("--scenario")) {
      origin = opt["--scenario"];
      j = rig::protocols::read_json_file(origin);
      base = fs::path(origin).parent_path().string();
      if (base.empty()) base = ".";
    } else {
      j = {{"name", "cli"}, {"surface", "table"}, {"height_m", 0.56}, {"duration_s", 20}};
    }
    auto set = [&](const char* flag, auto apply) {
      if (opt.count(flag)) apply(opt[flag]);
    };
    set("--surface", [&](const std::string& v) {
      // A bare name resolves against the fixtures; a file path against the working directory.
      const bool is_file = v.find('/') != std::string::npos || v.ends_with(".json");
      j["surface"] = is_file ? fs::absolute(v).string() : v;
    });
    set("--height", [&](const std::string& v) { j["height_m"] = to_number("--height", v); });
    set("--profile", [&](const std::string& v) { j["profile"]["type"] = v; });
    set("--speed", [&](const std::string& v) { j["profile"]["speed_mps"] = to_number("--speed", v); });
    set("--x-min", [&](const std::string& v) { j["profile"]["x_min_m"] = to_number("--x-min", v); });
    set("--x-max", [&](const std::string& v) { j["profile"]["x_max_m"] = to_number("--x-max", v); });
    set("--thrust", [&](const std::string& v) { j["motors"]["thrust"] = to_number("--thrust", v); });
    set("--temp", [&](const std::string& v) { j["air"]["temperature_c"] = to_number("--temp", v); });
    set("--humidity", [&](const std::string& v) { j["air"]["humidity_pct"] = to_number("--humidity", v); });
    set("--duration", [&](const std::string& v) { j["duration_s"] = to_number("--duration", v); });
    set("--seed", [&](const std::string& v) { j["seed"] = to_number("--seed", v); });
    set("--schedule", [&](const std::string& v) { j["pulses"]["schedule"] = v; });
    set("--odr", [&](const std::string& v) { j["pulses"]["odr_div"] = to_number("--odr", v); });
    set("--samples", [&](const std::string& v) { j["pulses"]["samples"] = to_number("--samples", v); });
    set("--clock", [&](const std::string& v) { j["acoustics"]["clock"] = v; });
    const rig::sim::Scenario s = rig::sim::scenario_from_json(j, origin, base, fixtures + "/surfaces");

    const std::string prefix = opt["--out"];
    if (auto dir = fs::path(prefix).parent_path(); !dir.empty()) fs::create_directories(dir);
    std::ofstream log(prefix + ".rslog", std::ios::binary), truth(prefix + "_truth.csv"), imu(prefix + "_imu.csv");
    if (!log || !truth || !imu) return fail("cannot write to '" + prefix + ".*'");
    const std::size_t n = rig::sim::generate_recording(s, {&log, &truth, &imu});
    log.close();
    truth.close();
    imu.close();
    if (!log || !truth || !imu) return fail("write error on '" + prefix + ".*' (disk full?)");
    std::printf("rig-synth: %s: %zu records over %.1f s on %s at %.2f m (thrust %.2f, seed %llu) -> %s.rslog\n",
                s.name.c_str(), n, s.duration_s, s.surface.name.c_str(), s.stand.height_m, s.thrust,
                static_cast<unsigned long long>(s.seed), prefix.c_str());
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  return 0;
}
