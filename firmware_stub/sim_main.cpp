// rig-sim: the simulated rig. One process, one world, every device on its real transport.
//
//   rig-sim --config fixtures/sim.json [--seed N] [--run-dir DIR] [--sched fifo|rr|off[:PRIO]]
//
// Prints exactly one line to stdout once every endpoint is open:
//   READY {"evalkit":"<dir>/evalkit", "control":"<dir>/control.sock", ...}
// writes the same JSON to <dir>/ready.json, and serves until SIGINT/SIGTERM. Bad options or
// config: a one-line error on stderr and exit status 2.

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include "control/control_server.hpp"
#include "protocols/grbl_json.hpp"
#include "protocols/json_fields.hpp"
#include "rig/core/scheduling.hpp"
#include "rig/log/log.hpp"
#include "sim/devices/crazyflie_device.hpp"
#include "sim/devices/evalkit_device.hpp"
#include "sim/devices/grbl_device.hpp"
#include "sim/devices/iq_worker.hpp"
#include "sim/devices/natnet_device.hpp"
#include "sim/world/world.hpp"

namespace {

using namespace rig::sim;
using rig::elevate_this_thread;
using rig::SchedOutcome;
using rig::SchedRequest;
using rig::protocols::JsonReader;
using rig::protocols::read_json_file;
namespace fs = std::filesystem;

int usage_error(const std::string& msg) {
  std::cerr << "rig-sim: " << msg << "\n"
            << "usage: rig-sim --config FILE [--seed N] [--run-dir DIR] [--ephemeral-ports] [--sched POLICY]\n";
  return 2;
}

double num_field(const nlohmann::json& req, const char* key) {
  if (!req.contains(key) || !req[key].is_number())
    throw std::runtime_error(std::string("field '") + key + "' must be a number");
  return req[key].get<double>();
}

// A whole number in [lo, hi] (a sensor id, a byte count): anything else is refused with the
// field's name rather than cast (a cast of 1e300 to int is undefined).
long long int_field(const nlohmann::json& req, const char* key, long long lo, long long hi) {
  const double v = num_field(req, key);
  if (!(v >= static_cast<double>(lo) && v <= static_cast<double>(hi)) || v != std::floor(v))
    throw std::runtime_error(std::string("field '") + key + "' must be a whole number in [" + std::to_string(lo) +
                             ", " + std::to_string(hi) + "]");
  return static_cast<long long>(v);
}

std::string str_field(const nlohmann::json& req, const char* key) {
  if (!req.contains(key) || !req[key].is_string())
    throw std::runtime_error(std::string("field '") + key + "' must be a string");
  return req[key].get<std::string>();
}

// Whether the simulated devices kept real time (rig/../lag_meter.hpp): rigd marks a point
// recorded while "behind" grew as invalid.
nlohmann::json sim_status(const EvalKitDevice& kit, const NatNetDevice& mocap, const Crazyflie& cf) {
  const uint64_t behind = kit.lag().behind() + mocap.lag().behind() + cf.lag().behind();
  return {{"fell_behind", behind > 0},
          {"behind", behind},
          {"behind_limit_ms", LagMeter::kBehindS * 1e3},
          {"lag",
           {{"evalkit", kit.lag().to_json()}, {"natnet", mocap.lag().to_json()}, {"crazyflie", cf.lag().to_json()}}}};
}

// crazyflie.radio: what the Crazyflie's radio is tuned to, and the air's loss.
void read_radio(const rig::protocols::JsonReader& r, CrazyflieRadioConfig& rc) {
  r.only({"udp_port", "uri", "loss"});
  rc.port = static_cast<uint16_t>(r.number("udp_port", rc.port, 0, 65535));
  std::string why;
  const std::string uri = r.string("uri", rc.tuned.to_string());
  if (auto u = rig::protocols::crazyradio::parse_uri(uri, &why)) {
    rc.tuned = *u;
  } else {
    r.fail("uri", why);
  }
  rc.loss = r.number("loss", rc.loss, 0, 1);
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> opt;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::cout << "usage: rig-sim --config FILE [--seed N] [--run-dir DIR] [--ephemeral-ports] [--sched POLICY]\n"
                   "  --ephemeral-ports  bind UDP endpoints to free ports (parallel test runs); READY lists them\n"
                   "  --sched            fifo|rr|off[:PRIO] for the I/O and synthesis threads (default\n"
                   "                     $RIG_SCHED, else fifo:10; nice -10 where not permitted)\n";
      return 0;
    }
    if (a == "--ephemeral-ports") {
      opt[a] = "1";
      continue;
    }
    if (a != "--config" && a != "--seed" && a != "--run-dir" && a != "--sched")
      return usage_error("unknown option '" + a + "'");
    if (i + 1 >= argc) return usage_error("option " + a + " needs a value");
    opt[a] = argv[++i];
  }
  if (!opt.count("--config")) return usage_error("--config FILE is required");
  const auto sched_or = rig::resolve_sched(opt.count("--sched") ? &opt["--sched"] : nullptr, SchedRequest{});
  if (!sched_or) return usage_error(sched_or.error().message);
  const SchedRequest sched = sched_or.value();
  uint64_t seed = 1;
  if (opt.count("--seed")) {
    char* end = nullptr;
    seed = std::strtoull(opt["--seed"].c_str(), &end, 10);
    if (*end != '\0' || opt["--seed"].empty()) return usage_error("--seed '" + opt["--seed"] + "' is not a number");
  }
  // The same logging as rigd's (stderr, or the journal under systemd; SPDLOG_LEVEL), logger "sim".
  rig::log::Options lo;
  lo.ident = "rig-sim";
  if (auto st = rig::log::setup(lo); !st) return usage_error(st.error().message);
  struct LogShutdown {
    ~LogShutdown() { rig::log::shutdown(); }  // after the devices below are gone
  } log_shutdown;
  const auto sim_log = rig::log::get("sim");

  try {
    const std::string cfg_path = opt["--config"];
    const nlohmann::json cfg = read_json_file(cfg_path);
    JsonReader top(cfg, cfg_path);
    top.only({"world", "evalkit", "stand", "crazyflie", "natnet"});
    if (!top.has("world")) top.fail("world", "is required");
    const std::string base = fs::path(cfg_path).parent_path().string();
    WorldConfig wc = world_config_from_json(cfg.at("world"), cfg_path, base.empty() ? "." : base);
    double kit_baud = 921600, stand_baud = 115200;
    if (auto k = top.object("evalkit")) {
      k->only({"baud"});
      kit_baud = k->number("baud", kit_baud, 0, 1e8);
    }
    NatNetConfig nc;
    if (auto n = top.object("natnet")) {
      n->only({"command_port", "data_port", "rate_hz", "rigid_body_id", "rigid_body_name", "markers_m",
               "marker_diameter_m", "position_noise_m", "latency_ms", "untracked_probability", "client_timeout_s",
               "also_to_data_port"});
      nc.command_port = static_cast<uint16_t>(n->number("command_port", nc.command_port, 0, 65535));
      nc.data_port = static_cast<uint16_t>(n->number("data_port", nc.data_port, 0, 65535));
      nc.rate_hz = n->number("rate_hz", nc.rate_hz, 1, 360);
      nc.rigid_body_id = static_cast<int32_t>(n->number("rigid_body_id", nc.rigid_body_id, 0, 1e6));
      nc.rigid_body_name = n->string("rigid_body_name", nc.rigid_body_name);
      if (n->has("markers_m")) {
        const auto& ms = n->raw().at("markers_m");
        if (!ms.is_array() || ms.empty() || ms.size() > 100) n->fail("markers_m", "must be 1 to 100 [x, y, z] arrays");
        nc.markers_m.clear();
        for (const auto& m : ms) {
          if (!m.is_array() || m.size() != 3 || !m[0].is_number() || !m[1].is_number() || !m[2].is_number() ||
              std::abs(m[0].get<double>()) > 1 || std::abs(m[1].get<double>()) > 1 || std::abs(m[2].get<double>()) > 1)
            n->fail("markers_m", "must hold [x, y, z] arrays of numbers within 1 m of the pivot");
          nc.markers_m.push_back({m[0].get<double>(), m[1].get<double>(), m[2].get<double>()});
        }
      }
      nc.marker_diameter_m = n->number("marker_diameter_m", nc.marker_diameter_m, 0.001, 0.1);
      nc.position_noise_m = n->number("position_noise_m", nc.position_noise_m, 0, 0.1);
      nc.latency_s = n->number("latency_ms", nc.latency_s * 1e3, 0, 500) * 1e-3;
      nc.untracked_probability = n->number("untracked_probability", nc.untracked_probability, 0, 1);
      nc.client_timeout_s = n->number("client_timeout_s", nc.client_timeout_s, 0.1, 3600);
      nc.also_to_data_port = n->boolean("also_to_data_port", nc.also_to_data_port);
    }
    CrazyflieConfig cc;
    CrazyflieRadioConfig rc;
    rc.tuned = *rig::protocols::crazyradio::parse_uri("radio://0/80/2M/E7E7E7E7E7");
    if (auto c = top.object("crazyflie")) {
      c->only({"udp_port", "link_timeout_ms", "protocol_version", "light", "hover_thrust", "radio"});
      if (auto r = c->object("radio")) read_radio(*r, rc);
      cc.hover_thrust = c->number("hover_thrust", cc.hover_thrust, 0, 1);
      cc.udp_port = static_cast<uint16_t>(c->number("udp_port", cc.udp_port, 0, 65535));
      cc.link_timeout_s = c->number("link_timeout_ms", cc.link_timeout_s * 1e3, 10, 1e6) * 1e-3;
      cc.protocol_version = static_cast<uint8_t>(c->number("protocol_version", cc.protocol_version, 1, 255));
      cc.light = c->number("light", cc.light, 0, 1);
    }
    if (opt.count("--ephemeral-ports")) nc.command_port = nc.data_port = cc.udp_port = rc.port = 0;
    GrblConfig gc;
    gc.has_z = wc.has_z;
    if (auto s = top.object("stand")) {
      s->only({"baud", "settings", "boot_x_mm", "boot_z_mm", "eeprom_lost"});
      gc.eeprom_lost = s->boolean("eeprom_lost", false);
      stand_baud = s->number("baud", stand_baud, 0, 1e8);
      gc.boot_x_mm = s->number("boot_x_mm", gc.boot_x_mm, -10000, 0);
      gc.boot_z_mm = s->number("boot_z_mm", gc.boot_z_mm, -10000, 0);
      if (auto st = s->object("settings")) gc.settings = rig::protocols::grbl::settings_from_json(*st);
    }

    std::string dir = opt.count("--run-dir") ? opt["--run-dir"] : "";
    if (dir.empty()) {
      char tmpl[] = "/tmp/rig-sim.XXXXXX";
      if (!::mkdtemp(tmpl)) throw std::runtime_error("cannot create a run directory in /tmp");
      dir = tmpl;
    }
    fs::create_directories(dir);

    boost::asio::io_context io;
    SimTime time;
    World world(wc, seed);
    IqWorker worker(io, IqModel(wc.acoustics, world.sensors(), world.surface(wc.surface), seed));
    EvalKitDevice kit(io, world, time, worker, dir + "/evalkit", kit_baud);
    GrblDevice stand(io, world, time, dir + "/stand", gc, stand_baud);
    NatNetDevice mocap(io, world, time, nc, seed);
    Crazyflie cf(io, world, time, cc, seed);
    CrazyflieUdp cf_udp(io, cf, cc.udp_port);
    CrazyflieRadio cf_radio(io, cf, rc, seed);
    CrazyflieCpx cf_serial(io, cf, dir + "/cf_serial");

    ControlServer control(
        io, dir + "/control.sock", dir + "/truth.jsonl",
        [&](const nlohmann::json& req) -> nlohmann::json {
          const std::string cmd = req["cmd"];
          const double now = time.now();
          if (cmd == "ping") return {{"t", now}};
          if (cmd == "status") return sim_status(kit, mocap, cf);
          if (cmd == "truth") {
            const Truth t = world.truth(now);
            const auto m = stand.mpos();
            return {{"t", t.t},
                    {"stand_state", stand.state_name()},
                    {"stand_mpos", {m[0], m[1], m[2]}},
                    {"x_m", t.body.pos.x},
                    {"vx_mps", t.body.vel.x},
                    {"z_m", t.body.pos.z},
                    {"height_m", t.sensor_height_m},
                    {"pitch_rad", t.body.pitch},
                    {"thrust", t.thrust},
                    {"motors_stopped_t", world.motors_stopped_t()},
                    {"cf_supervisor", cf.supervisor_bits()},
                    {"cf_log_blocks", cf.log_blocks()},
                    {"cf_radio",
                     {{"uplinks", cf_radio.stats().uplinks},
                      {"heard", cf_radio.stats().heard},
                      {"acks", cf_radio.stats().acks},
                      {"mistuned", cf_radio.stats().mistuned},
                      {"downlink_dropped", cf_radio.stats().downlink_dropped}}},
                    {"surface", t.surface},
                    {"temperature_c", t.temperature_c},
                    {"humidity_pct", t.humidity_pct}};
          }
          if (cmd == "surface") {
            world.set_default_surface(str_field(req, "name"));
            return {};
          }
          if (cmd == "height") {
            const double h = num_field(req, "value");
            if (!(h > 0.05 && h < 5)) throw std::runtime_error("field 'value': height must be in (0.05, 5) m");
            world.set_base_height(h);
            return {};
          }
          if (cmd == "temp" || cmd == "humidity") {
            AirState a = world.air();
            (cmd == "temp" ? a.temperature_c : a.humidity_pct) = num_field(req, "value");
            world.set_air(a);
            return {};
          }
          if (cmd == "fault") {
            const std::string dev = str_field(req, "device"), kind = str_field(req, "kind");
            if (dev == "stand") {
              auto& ep = stand.endpoint();
              if (kind == "limit") {
                const std::string axis = req.contains("axis") ? str_field(req, "axis") : "X";
                if (axis != "X" && axis != "Z") throw std::runtime_error("field 'axis' must be X or Z");
                stand.trip_limit(axis[0]);
              } else if (kind == "limit-clear") {
                stand.clear_limits();
              } else if (kind == "reboot") {
                stand.reboot(req.contains("eeprom_lost") && req.at("eeprom_lost").is_boolean() &&
                             req.at("eeprom_lost").get<bool>());
              } else if (kind == "homing-fail") {
                stand.fail_next_homing();
              } else if (kind == "stall") {
                ep.set_stalled(true);
              } else if (kind == "unstall") {
                ep.set_stalled(false);
              } else if (kind == "drop") {
                ep.drop(req.contains("reopen_ms") ? num_field(req, "reopen_ms") / 1e3 : -1.0);
              } else if (kind == "reconnect") {
                ep.reopen();
              } else if (kind == "garbage") {
                stand.inject_garbage(
                    static_cast<std::size_t>(req.contains("bytes") ? int_field(req, "bytes", 1, 65536) : 32));
              } else {
                throw std::runtime_error("field 'kind': unknown stand fault '" + kind + "'");
              }
              return {{"t", now}};  // when it took effect, in sim time
            }
            if (dev == "crazyflie") {
              if (kind == "link-loss") {
                cf.link_loss(static_cast<double>(int_field(req, "ms", 0, 600000)) / 1e3);
              } else if (kind == "drop") {
                cf_serial.endpoint().drop(req.contains("reopen_ms") ? num_field(req, "reopen_ms") / 1e3 : -1.0);
              } else if (kind == "reconnect") {
                cf_serial.endpoint().reopen();
              } else if (kind == "radio-loss") {
                const double f = num_field(req, "fraction");
                if (!(f >= 0 && f <= 1)) throw std::runtime_error("field 'fraction' must be in [0, 1]");
                cf_radio.set_loss(f);
              } else {
                throw std::runtime_error("field 'kind': unknown crazyflie fault '" + kind + "'");
              }
              return {};
            }
            if (dev == "natnet") {
              if (kind == "dropout") {
                mocap.dropout(static_cast<double>(int_field(req, "ms", 0, 600000)) / 1e3);
              } else if (kind == "silent") {
                mocap.set_silent(true);
              } else if (kind == "resume") {
                mocap.set_silent(false);
              } else {
                throw std::runtime_error("field 'kind': unknown natnet fault '" + kind + "'");
              }
              return {};
            }
            if (dev != "evalkit") throw std::runtime_error("field 'device': unknown device '" + dev + "'");
            if (kind == "stall") {
              kit.endpoint().set_stalled(true);
            } else if (kind == "unstall") {
              kit.endpoint().set_stalled(false);
            } else if (kind == "drop") {
              kit.endpoint().drop(req.contains("reopen_ms") ? num_field(req, "reopen_ms") / 1e3 : -1.0);
            } else if (kind == "reconnect") {
              kit.endpoint().reopen();
            } else if (kind == "garbage") {
              kit.inject_garbage(
                  static_cast<std::size_t>(req.contains("bytes") ? int_field(req, "bytes", 1, 65536) : 64));
            } else if (kind == "no-echo") {
              kit.faults().no_echo_sensor = static_cast<int>(int_field(req, "sensor", 0, 15));
            } else if (kind == "lag") {
              const double ms = num_field(req, "ms");
              if (!(ms >= 0 && ms <= 10000)) throw std::runtime_error("field 'ms' must be in [0, 10000]");
              kit.faults().lag_s = ms / 1e3;
            } else if (kind == "drop-records") {
              const double n = num_field(req, "count");
              if (!(n >= 1 && n <= 1e6)) throw std::runtime_error("field 'count' must be in [1, 1e6]");
              kit.faults().drop_records = static_cast<uint64_t>(n);
            } else if (kind == "drift") {
              const int sensor = static_cast<int>(int_field(req, "sensor", 0, 15));
              const double rad = req.contains("rad") ? num_field(req, "rad") : 0.0;
              const double per_s = req.contains("rad_per_h") ? num_field(req, "rad_per_h") / 3600 : 0.0;
              if (!(std::abs(rad) <= 3.2 && std::abs(per_s) <= 1))
                throw std::runtime_error("field 'rad' must be within ±3.2 and 'rad_per_h' within ±3600");
              auto& f = kit.faults();
              f.drift_sensor = sensor;
              f.drift_rad = rad;
              f.drift_rad_per_s = per_s;
              f.drift_t0_s = now;
            } else if (kind == "saturate") {
              kit.faults().saturate_sensor = static_cast<int>(int_field(req, "sensor", 0, 15));
            } else if (kind == "clear") {
              kit.faults() = EvalKitFaults{};
              kit.endpoint().set_stalled(false);
            } else {
              throw std::runtime_error("field 'kind': unknown evalkit fault '" + kind + "'");
            }
            return {};
          }
          throw std::runtime_error("unknown command '" + cmd + "'");
        },
        [&] { return time.now(); });

    // Once a second: a device that fell further behind is logged in truth.jsonl.
    boost::asio::steady_timer lag_timer(io);
    uint64_t logged_behind = 0;
    std::function<void()> watch_lag = [&] {
      lag_timer.expires_after(std::chrono::seconds(1));
      lag_timer.async_wait([&](boost::system::error_code ec) {
        if (ec) return;
        nlohmann::json st = sim_status(kit, mocap, cf);
        if (st["behind"].get<uint64_t>() > logged_behind) {
          logged_behind = st["behind"];
          st["event"] = "fell_behind";
          control.log(st);
        }
        watch_lag();
      });
    };
    watch_lag();

    boost::asio::signal_set signals(io, SIGINT, SIGTERM);
    signals.async_wait([&](boost::system::error_code, int) { io.stop(); });

    // The simulated devices must keep real time like the hardware they stand in for.
    const SchedOutcome io_sched = elevate_this_thread(sched), synth_sched = worker.elevate(sched);
    sim_log->info("scheduling: I/O thread {}, synthesis {}", io_sched.summary, synth_sched.summary);
    const nlohmann::json ready = {{"evalkit", kit.endpoint().link()},
                                  {"stand", stand.endpoint().link()},
                                  {"natnet", "127.0.0.1:" + std::to_string(mocap.command_port())},
                                  {"natnet_data_port", mocap.data_port()},
                                  {"crtp_udp", "127.0.0.1:" + std::to_string(cf_udp.port())},
                                  {"crazyradio", "127.0.0.1:" + std::to_string(cf_radio.port())},
                                  {"cf_serial", cf_serial.endpoint().link()},
                                  {"control", control.path()},
                                  {"truth_log", dir + "/truth.jsonl"},
                                  {"run_dir", dir},
                                  {"seed", seed},
                                  {"scheduling", {{"io", io_sched.summary}, {"synthesis", synth_sched.summary}}},
                                  {"fell_behind", false},
                                  {"behind_limit_ms", LagMeter::kBehindS * 1e3},
                                  {"pid", ::getpid()}};
    {
      std::ofstream f(dir + "/ready.json");
      f << ready.dump(2) << "\n";
    }
    std::cout << "READY " << ready.dump() << std::endl;
    io.run();
    sim_log->info("shutting down");
  } catch (const std::exception& e) {
    std::cerr << "rig-sim: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
