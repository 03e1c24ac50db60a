#include "metrics.hpp"

#include <sstream>

namespace rig::api {

std::string metrics_text(const ApiContext& ctx) {
  const auto& c = ctx.daemon.counters();
  std::ostringstream o;
  auto metric = [&](const char* name, const char* type, const char* help, double v) {
    o << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n" << name << " " << v << "\n";
  };
  metric("rigd_pulses_total", "counter", "Raw pulse records received from the kit.", static_cast<double>(c.pulses));
  metric("rigd_mocap_samples_total", "counter", "Mocap frames recorded.", static_cast<double>(c.mocap_samples));
  metric("rigd_telemetry_samples_total", "counter", "Crazyflie log samples recorded.",
         static_cast<double>(c.telemetry_samples));
  o << "# HELP rigd_points_total Sweep points committed, by status.\n# TYPE rigd_points_total counter\n"
    << "rigd_points_total{status=\"done\"} " << c.points_done << "\nrigd_points_total{status=\"failed\"} "
    << c.points_failed << "\nrigd_points_total{status=\"invalid\"} " << c.points_invalid << "\n";
  metric("rigd_runs_started_total", "counter", "Runs started or resumed.", static_cast<double>(c.runs_started));
  metric("rigd_estops_total", "counter", "E-stops.", static_cast<double>(c.estops));
  metric("rigd_pulse_pair_rate", "gauge", "Pulse pairs per second over the last point.", c.last_pair_rate);
  metric("rigd_writer_queue_depth", "gauge", "Jobs waiting for the SQLite writer thread.",
         static_cast<double>(ctx.daemon.writer().queue_depth()));
  metric("rigd_writer_queue_max", "gauge", "Deepest the writer queue has been.",
         static_cast<double>(ctx.daemon.writer().max_queue_depth()));
  metric("rigd_reader_queue_depth", "gauge", "Queries waiting for a reader thread.",
         static_cast<double>(ctx.readers.queue_depth()));
  metric("rigd_sweep_running", "gauge", "1 while a sweep runs.", ctx.daemon.busy() ? 1 : 0);
  const auto st = ctx.daemon.status();
  o << "# HELP rigd_device_health Device health: 0 ok, 1 degraded, 2 faulted.\n# TYPE rigd_device_health gauge\n";
  for (const auto& [dev, d] : st["devices"].items()) {
    const std::string h = d["health"];
    o << "rigd_device_health{device=\"" << dev << "\"} " << (h == "ok" ? 0 : h == "degraded" ? 1 : 2) << "\n";
  }
  const auto& loop = ctx.daemon.loop_monitor();
  o << "# HELP rigd_io_loop_lateness_seconds How late the I/O thread ran a timer due every 20 ms.\n"
    << "# TYPE rigd_io_loop_lateness_seconds histogram\n";
  for (std::size_t i = 0; i < loop.buckets().size(); ++i) {
    o << "rigd_io_loop_lateness_seconds_bucket{le=\""
      << (i < daemon::LoopMonitor::kBuckets.size() ? std::to_string(daemon::LoopMonitor::kBuckets[i]) : "+Inf")
      << "\"} " << loop.buckets()[i] << "\n";
  }
  o << "rigd_io_loop_lateness_seconds_sum " << loop.sum_s() << "\nrigd_io_loop_lateness_seconds_count " << loop.count()
    << "\n";
  if (ctx.server) o << ctx.server->prometheus();
  return o.str();
}

}  // namespace rig::api
