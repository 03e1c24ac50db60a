#include "rig/daemon/bench_check.hpp"

#include <cmath>
#include <cstdio>
#include <optional>

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/use_awaitable.hpp>

#include "rig/core/await.hpp"
#include "rig/core/host_port.hpp"
#include "rig/devices/crtp_drone.hpp"
#include "rig/devices/grbl_linear_stage.hpp"
#include "rig/devices/natnet_mocap_source.hpp"
#include "rig/devices/redswallow_kit.hpp"

namespace rig::daemon {
namespace asio = boost::asio;

namespace {

using Lines = std::vector<CheckLine>;

// A driver's completion resumes the coroutine inside the driver's own read handler. The serial
// drivers stop touching themselves once destroyed there; the UDP ones (mocap, the Crazyflie's
// links) re-arm their socket after the callback. Going back to the event loop before a driver on
// this frame is closed or destroyed lets every handler unwind first.
asio::awaitable<void> unwind(asio::io_context& io) {
  co_await asio::post(io, asio::use_awaitable);
}

std::string port_fix(const char* what) {
  return std::string("is the ") + what + " plugged in and powered? `rigctl ports` lists the ports; set " +
         (what[0] == 's' ? "stand.port" : "evalkit.port") +
         " to its path or USB identity; is another program using it?";
}

// An endpoint that could not be resolved arrives as "!<why>".
bool unresolved(Lines& out, const std::string& ep, const char* device, const char* check, const std::string& fix) {
  if (ep.empty() || ep[0] != '!') return false;
  out.push_back({device, check, ep.substr(1), false, fix});
  return true;
}

asio::awaitable<void> check_stand(asio::io_context& io, const sweep::Bench& b, const std::string& path, Lines& out) {
  if (unresolved(out, path, "stand", "port and Grbl banner", port_fix("stand"))) co_return;
  devices::GrblConfig gc;
  gc.path = path;
  gc.baud = b.stand.baud;
  gc.has_z = b.stand.has_z;
  gc.expected = b.stand.grbl_settings;
  gc.write_settings = false;  // a check changes nothing
  devices::GrblLinearStage stand(io, gc);
  const Status s = co_await await_status([&](auto d) { stand.connect(d); });
  co_await unwind(io);
  if (stand.banner_version().empty()) {
    out.push_back({"stand", "port and Grbl banner", s ? "no banner" : s.error().message, false,
                   port_fix("stand") + " A Grbl 1.1 controller prints 'Grbl 1.1h' after a reset at " +
                       std::to_string(b.stand.baud) + " baud (stand.baud)."});
    co_return;
  }
  out.push_back({"stand", "port and Grbl banner", "Grbl " + stand.banner_version() + " on " + path, true, ""});
  const Status info = co_await await_status([&](auto d) { stand.command("$I", d); });
  co_await unwind(io);
  const auto ver = stand.feedback("VER");
  out.push_back({"stand", "build info ($I)", ver ? "VER:" + *ver : (info ? "no [VER:] line" : info.error().message),
                 ver.has_value(), "not a Grbl 1.1 controller? flash Grbl 1.1h onto the stand's Arduino"});
  const bool settings_ok = s.ok() || s.error().message.find("setting") == std::string::npos;
  out.push_back({"stand", "settings ($$ vs bench)",
                 settings_ok ? std::to_string(stand.settings().size()) + " settings read, " +
                                   std::to_string(b.stand.grbl_settings.size()) + " checked: all match"
                             : s.error().message,
                 settings_ok,
                 "send $N=value on the controller (rigctl console), or set stand.write_settings: true and let rigd "
                 "write them"});
  stand.close();
}

asio::awaitable<void> check_kit(asio::io_context& io, const sweep::Bench& b, const std::string& path, Lines& out) {
  if (unresolved(out, path, "evalkit", "port and !hello", port_fix("evalkit"))) co_return;
  devices::RedSwallowKit kit(io, path, b.kit.baud);
  const Status s = co_await await_status([&](auto d) { kit.connect(d); });
  co_await unwind(io);
  if (!s) {
    out.push_back({"evalkit", "port and !hello", s.error().message, false,
                   port_fix("evalkit") + " Is batrig's kit firmware flashed (README \"Flashing the kit\")?"});
    co_return;
  }
  const auto& h = kit.identity();
  std::string sensors;
  for (const auto& [id, fop] : h.sensors) {
    sensors +=
        (sensors.empty() ? "" : ", ") + std::string(1, static_cast<char>('A' + id)) + " " + std::to_string(fop) + " Hz";
  }
  out.push_back({"evalkit", "port and !hello", h.firmware + ", sensors " + sensors, true, ""});
  const auto has = [&](int id) {
    for (const auto& [sid, fop] : h.sensors)
      if (sid == id && fop > 0) return true;
    return false;
  };
  const bool pair = has(b.kit.sensor_a) && has(b.kit.sensor_b);
  char want[64];
  std::snprintf(want, sizeof want, "sensor_a %c and sensor_b %c", 'A' + b.kit.sensor_a, 'A' + b.kit.sensor_b);
  out.push_back({"evalkit", "sensors", std::string(want) + (pair ? " present" : " not both reported by the kit"), pair,
                 "plug the ICU sensors into the ports the bench names, or set evalkit.sensor_a / sensor_b to the "
                 "ports the kit reports"});
  kit.close();
}

asio::awaitable<void> check_mocap(asio::io_context& io, const sweep::Bench& b, const std::string& address, Lines& out) {
  const auto hp = parse_host_port(address);
  if (!hp) {
    out.push_back({"mocap", "NatNet server", "'" + address + "' is not host:port", false, "fix mocap.address"});
    co_return;
  }
  devices::NatNetMocapSource mocap(io, hp->first, hp->second, b.mocap.rigid_body_id);
  const Status s = co_await await_status([&](auto d) { mocap.connect(d); });
  co_await unwind(io);
  const bool server = s.ok() || s.error().message.find("rigid body") != std::string::npos;
  if (!server) {
    out.push_back({"mocap", "NatNet server", s.error().message, false,
                   "is Motive running with streaming on (Edit > Settings > Streaming: Broadcast Frame Data, "
                   "Local Interface on the lab network)? is mocap.address its command port (1510)?"});
    co_return;
  }
  const auto& si = mocap.server();
  char v[128];
  std::snprintf(v, sizeof v, "%s %d.%d, NatNet %d.%d at %s", si.app_name.c_str(), si.app_version[0], si.app_version[1],
                si.natnet_version[0], si.natnet_version[1], address.c_str());
  out.push_back({"mocap", "NatNet server", v, true, ""});
  out.push_back({"mocap", "rigid body " + std::to_string(b.mocap.rigid_body_id),
                 s ? "'" + mocap.body_name() + "' streamed" : s.error().message, s.ok(),
                 "create the rigid body on the drone's markers in Motive, or set mocap.rigid_body_id to its "
                 "Streaming ID"});
  mocap.close();
}

std::string link_fix(const sweep::Bench& b) {
  if (b.drone.link.rfind("radio://", 0) == 0) {
    return "is the Crazyflie on and the Crazyradio plugged in (rigctl ports)? channel, rate and address must be "
           "those in the Crazyflie's config (cfclient: Connect > Configure 2.x)";
  }
  return "is the Crazyflie (or its UDP bridge) on at " + b.drone.link + "?";
}

asio::awaitable<void> check_drone(asio::io_context& io, const sweep::Bench& b, const Endpoints& ep, Lines& out) {
  auto link = devices::make_crtp_link(io, ep.drone, ep.dongle);
  if (!link) {
    out.push_back({"crazyflie", "link", link.error().message, false, "fix crazyflie.link in the bench file"});
    co_return;
  }
  devices::CrtpDrone cf(io, std::move(link.value()));
  const Status s = co_await await_status([&](auto d) { cf.connect(d); });
  co_await unwind(io);
  if (!s) {
    out.push_back({"crazyflie", "link and protocol", s.error().message, false, link_fix(b)});
    co_return;
  }
  out.push_back({"crazyflie", "link and protocol",
                 "CRTP protocol " + std::to_string(cf.protocol_version()) + " over " + b.drone.link +
                     (ep.drone != b.drone.link ? " (" + ep.drone + ")" : ""),
                 true, ""});
  const auto deck = co_await await_result<double>([&](auto d) { cf.get_param("deck.bcFlow2", d); });
  co_await unwind(io);
  const bool flow = deck && *deck == 1;
  out.push_back(
      {"crazyflie", "Flow deck v2",
       deck ? (flow ? "detected (deck.bcFlow2 = 1)" : "not detected (deck.bcFlow2 = 0)") : deck.error().message, flow,
       "seat the Flow deck v2 under the Crazyflie (its pins fully in) and power-cycle it"});
  if (const auto q = cf.link_quality()) {
    const bool good = q->ack_rate() >= 0.9;
    char r[128];
    std::snprintf(r, sizeof r, "%.1f %% of %llu transfers ACKed, %s", 100 * q->ack_rate(),
                  static_cast<unsigned long long>(q->transfers), q->safelink ? "safelink on" : "no safelink");
    out.push_back({"crazyflie", "radio link quality", r, good,
                   "move the Crazyradio closer (a USB extension), or change to a channel free of Wi-Fi"});
  }
  cf.stop_motors();
  cf.close();
}

// A free function, not a capturing lambda: the coroutine frame keeps its parameters.
asio::awaitable<void> check_all(asio::io_context& io, const sweep::Bench& b, const Endpoints& ep, Lines& out,
                                bool& done) {
  co_await check_stand(io, b, ep.stand, out);
  co_await check_kit(io, b, ep.kit, out);
  co_await check_mocap(io, b, ep.mocap, out);
  co_await check_drone(io, b, ep, out);
  done = true;
}

}  // namespace

std::vector<CheckLine> check_bench(asio::io_context& io, const sweep::Bench& bench, const Endpoints& ep) {
  Lines out;
  bool done = false;
  asio::co_spawn(io, check_all(io, bench, ep, out, done), asio::detached);
  while (!done && !io.stopped()) io.run_one();
  // Let the closed drivers' cancelled operations finish before they are gone.
  io.poll();
  return out;
}

std::string format_check_table(const std::vector<CheckLine>& lines) {
  std::string t;
  int failed = 0;
  for (const auto& l : lines) {
    char head[96];
    std::snprintf(head, sizeof head, "%-4s  %-10s %-24s ", l.pass ? "PASS" : "FAIL", l.device.c_str(), l.check.c_str());
    t += head + l.result + "\n";
    if (!l.pass) {
      ++failed;
      t += std::string(42, ' ') + "fix: " + l.fix + "\n";
    }
  }
  t += failed ? std::to_string(failed) + " of " + std::to_string(lines.size()) + " checks failed\n"
              : "all " + std::to_string(lines.size()) + " checks passed\n";
  return t;
}

}  // namespace rig::daemon
