#include "rig/sweep/bench.hpp"

#include "protocols/crazyradio.hpp"
#include "protocols/grbl_json.hpp"
#include "protocols/json_fields.hpp"

namespace rig::sweep {
using protocols::JsonReader;

namespace {

// The limits rigd enforces must lie inside the controller's own.
void check_against_controller(const StandBench& st, const protocols::JsonReader& s) {
  namespace gs = protocols::grbl::setting;
  const auto& g = st.grbl_settings;
  if (auto it = g.find(gs::kMaxRate); it != g.end() && st.max_speed_mps * 60000 > it->second + 1e-6)
    s.fail("max_speed_mps", "exceeds the controller's $110 (" + std::to_string(it->second) + " mm/min)");
  if (auto it = g.find(gs::kTravel); it != g.end() && st.x_min_mm < -it->second - 1e-6)
    s.fail("x_min_mm", "lies beyond the controller's travel $130 (" + std::to_string(it->second) + " mm)");
}

transport::PortSpec port_spec(const JsonReader& dev, const std::string& key) {
  if (!dev.has(key))
    dev.fail(key, "is required: a path (\"/dev/ttyACM0\") or {\"vid\":\"0483\",\"pid\":\"5740\",\"serial\":\"…\"}");
  const auto& v = dev.raw().at(key);
  transport::PortSpec s;
  if (v.is_string()) {
    s.path = v.get<std::string>();
    if (s.path.empty()) dev.fail(key, "must not be empty");
    return s;
  }
  auto o = dev.object(key);
  o->only({"vid", "pid", "serial"});
  auto hex = [&](const char* k) {
    const std::string h = o->string(k, "");
    if (h.empty()) return -1;
    char* end = nullptr;
    const long x = std::strtol(h.c_str(), &end, 16);
    if (*end != '\0' || x < 0 || x > 0xFFFF) o->fail(k, "must be a 4-digit hex USB id, e.g. \"0483\"");
    return static_cast<int>(x);
  };
  s.vid = hex("vid");
  s.pid = hex("pid");
  s.serial = o->string("serial", "");
  if (s.vid < 0 && s.pid < 0 && s.serial.empty()) o->fail("", "needs vid, pid or serial");
  return s;
}

}  // namespace

Bench bench_from_json(const nlohmann::json& j, const std::string& origin) {
  JsonReader r(j, origin);
  r.only({"id", "description", "simulated", "sim_config", "database", "scheduling", "stand", "evalkit", "mocap",
          "crazyflie", "api"});
  Bench b;
  b.origin = origin;
  b.id = r.string("id");
  b.description = r.string("description", "");
  b.simulated = r.boolean("simulated", false);
  b.sim_config = r.string("sim_config", "");
  if (b.simulated && b.sim_config.empty()) r.fail("sim_config", "is required when simulated is true");
  b.database = r.string("database", b.database);
  if (r.has("scheduling")) {
    auto s = parse_sched(r.string("scheduling"));
    if (!s) r.fail("scheduling", s.error().message);
    b.scheduling = s.value();
  }
  for (const char* dev : {"stand", "evalkit", "mocap", "crazyflie"})
    if (!r.has(dev)) r.fail(dev, "is required");

  auto s = r.object("stand");
  s->only({"port", "baud", "x_min_mm", "x_max_mm", "has_z", "z_min_mm", "z_max_mm", "z_mm_per_m", "height_m",
           "max_speed_mps", "accel_mps2", "rail_centre_mm", "home", "grbl_settings", "write_settings"});
  b.stand.port = port_spec(*s, "port");
  b.stand.baud = static_cast<unsigned>(s->number("baud", b.stand.baud, 1200, 4e6));
  b.stand.x_min_mm = s->number("x_min_mm", -10000, 0);
  b.stand.x_max_mm = s->number("x_max_mm", -10000, 0);
  if (!(b.stand.x_max_mm > b.stand.x_min_mm)) s->fail("x_max_mm", "must be greater than x_min_mm");
  b.stand.has_z = s->boolean("has_z", false);
  b.stand.z_min_mm = s->number("z_min_mm", b.stand.z_min_mm, -10000, 0);
  b.stand.z_max_mm = s->number("z_max_mm", b.stand.z_max_mm, -10000, 0);
  if (b.stand.has_z && !(b.stand.z_max_mm > b.stand.z_min_mm)) s->fail("z_max_mm", "must be greater than z_min_mm");
  b.stand.z_mm_per_m = s->number("z_mm_per_m", b.stand.z_mm_per_m, 1, 1e6);
  b.stand.height_at_z_min_m = s->number("height_m", 0.02, 5.0);
  b.stand.max_speed_mps = s->number("max_speed_mps", b.stand.max_speed_mps, 0.01, 10);
  b.stand.accel_mps2 = s->number("accel_mps2", b.stand.accel_mps2, 0.01, 100);
  b.stand.rail_centre_mm = s->number("rail_centre_mm", (b.stand.x_min_mm + b.stand.x_max_mm) / 2, -10000, 0);
  b.stand.home = s->string("home", b.stand.home);
  if (b.stand.home != "home" && b.stand.home != "unlock") s->fail("home", "must be \"home\" or \"unlock\"");
  if (auto g = s->object("grbl_settings")) b.stand.grbl_settings = protocols::grbl::settings_from_json(*g);
  b.stand.write_settings = s->boolean("write_settings", false);
  check_against_controller(b.stand, *s);

  auto k = r.object("evalkit");
  k->only({"port", "baud", "baseline_m", "sensor_model", "sensor_a", "sensor_b", "phase_sign"});
  b.kit.port = port_spec(*k, "port");
  b.kit.baud = static_cast<unsigned>(k->number("baud", b.kit.baud, 1200, 1.2e7));
  b.kit.baseline_m = k->number("baseline_m", b.kit.baseline_m, 0.005, 0.5);
  b.kit.sensor_model = k->string("sensor_model", b.kit.sensor_model);
  b.kit.sensor_a = static_cast<int>(k->number("sensor_a", 0, 0, 7));
  b.kit.sensor_b = static_cast<int>(k->number("sensor_b", 1, 0, 7));
  if (b.kit.sensor_a == b.kit.sensor_b) k->fail("sensor_b", "must differ from sensor_a");
  b.kit.phase_sign = k->number("phase_sign", 1, -1, 1);
  if (b.kit.phase_sign != 1 && b.kit.phase_sign != -1) k->fail("phase_sign", "must be +1 or -1");

  auto m = r.object("mocap");
  m->only({"address", "rigid_body_id"});
  b.mocap.address = m->string("address", b.mocap.address);
  if (b.mocap.address.rfind("sim:", 0) != 0 && b.mocap.address.find(':') == std::string::npos) {
    m->fail("address", "must be host:port or sim:<key>");
  }
  b.mocap.rigid_body_id = static_cast<int32_t>(m->number("rigid_body_id", 1, 0, 1e6));

  auto c = r.object("crazyflie");
  c->only({"link", "simulated_dongle", "max_thrust"});
  b.drone.link = c->string("link", b.drone.link);
  if (b.drone.link.rfind("radio://", 0) == 0) {
    std::string why;
    if (!protocols::crazyradio::parse_uri(b.drone.link, &why)) c->fail("link", why);
  } else if (b.drone.link.rfind("udp://", 0) != 0 && b.drone.link.rfind("sim:", 0) != 0) {
    c->fail("link", "must be udp://host:port, radio://DEV/CHANNEL/RATE[/ADDRESS] or sim:<key>");
  }
  b.drone.simulated_dongle = c->string("simulated_dongle", "");
  if (!b.drone.simulated_dongle.empty() && b.drone.link.rfind("radio://", 0) != 0)
    c->fail("simulated_dongle", "only goes with a radio:// link");
  if (!b.drone.simulated_dongle.empty() && b.drone.simulated_dongle.rfind("sim:", 0) != 0 &&
      b.drone.simulated_dongle.find(':') == std::string::npos)
    c->fail("simulated_dongle", "must be host:port or sim:<key>");
  b.drone.max_thrust = c->number("max_thrust", b.drone.max_thrust, 0, 1);

  if (r.has("api")) {
    auto a = r.object("api");
    a->only(
        {"listen", "token", "token_file", "protect_reads", "protect_monitoring", "cors_origin", "tls_cert", "tls_key"});
    b.api.listen = a->string("listen", b.api.listen);
    if (b.api.listen.rfind(':') == std::string::npos) a->fail("listen", "must be address:port, e.g. 127.0.0.1:8080");
    b.api.token = a->string("token", "");
    b.api.token_file = a->string("token_file", "");
    if (!b.api.token.empty() && !b.api.token_file.empty()) a->fail("token", "give token or token_file, not both");
    if (!b.api.token.empty() && b.api.token.size() < 16) a->fail("token", "must be at least 16 characters");
    b.api.protect_reads = a->boolean("protect_reads", false);
    b.api.protect_monitoring = a->boolean("protect_monitoring", false);
    b.api.cors_origin = a->string("cors_origin", "");
    b.api.tls_cert = a->string("tls_cert", "");
    b.api.tls_key = a->string("tls_key", "");
    if (b.api.tls_cert.empty() != b.api.tls_key.empty())
      a->fail(b.api.tls_cert.empty() ? "tls_cert" : "tls_key", "give tls_cert and tls_key together");
  }
  return b;
}

Bench load_bench(const std::string& path) {
  return bench_from_json(protocols::read_json_file(path), path);
}

}  // namespace rig::sweep
