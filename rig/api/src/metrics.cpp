#include "metrics.hpp"

#include <charconv>
#include <string>

#include "rig/core/process_stats.hpp"
#include "rig/log/log.hpp"
#include "rig/version.hpp"

namespace rig::api {
namespace {

// Prometheus text format 0.0.4: "# HELP", "# TYPE", then samples. Counters and integer gauges
// print as integers (exact past 2^53 too); other values in the shortest form that reads back
// the same double.
class Exposition {
 public:
  void family(const char* name, const char* type, const char* help) {
    o_ += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
  }
  void sample(const std::string& name, uint64_t v) { o_ += name + " " + std::to_string(v) + "\n"; }
  void sample(const std::string& name, double v) {
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, v);
    o_ += name + " " + std::string(b, r.ptr) + "\n";
  }
  template <class T>
  void one(const char* name, const char* type, const char* help, T v) {
    family(name, type, help);
    sample(name, v);
  }
  std::string& text() { return o_; }

 private:
  std::string o_;
};

void process_series(Exposition& e) {
  const ProcessStats p = process_stats();
  e.one("process_cpu_seconds_total", "counter", "Total user and system CPU time spent in seconds.", p.cpu_seconds);
  e.one("process_resident_memory_bytes", "gauge", "Resident memory size in bytes.", p.resident_bytes);
  e.one("process_virtual_memory_bytes", "gauge", "Virtual memory size in bytes.", p.virtual_bytes);
  e.one("process_open_fds", "gauge", "Number of open file descriptors.", p.open_fds);
  e.one("process_max_fds", "gauge", "Maximum number of open file descriptors.", p.max_fds);
  e.one("process_start_time_seconds", "gauge", "Start time of the process since the Unix epoch in seconds.",
        p.start_time_s);
  e.family("rig_build_info", "gauge", "The running rigd's version (value 1).");
  e.sample(std::string("rig_build_info{version=\"") + kVersion + "\"}", uint64_t{1});
}

// The Crazyradio link's quality, when the Crazyflie is reached by radio.
void radio_series(Exposition& e, const nlohmann::json& devices) {
  const auto cf = devices.find("crazyflie");
  if (cf == devices.end() || !cf->contains("link")) return;
  const auto& l = (*cf)["link"];
  const auto count = [&](const char* k) { return l.value(k, uint64_t{0}); };
  e.one("rigd_radio_transfers_total", "counter", "Packets sent to the Crazyradio (data and polls, resends included).",
        count("transfers"));
  e.one("rigd_radio_acks_total", "counter", "Transfers the Crazyflie acknowledged.", count("acked"));
  e.one("rigd_radio_retries_total", "counter", "The dongle's retransmissions before an ACK.", count("retries"));
  e.one("rigd_radio_power_detected_total", "counter", "ACKs received above the power detector's threshold.",
        count("power_detected"));
  e.one("rigd_radio_dropped_total", "counter", "Uplink packets dropped from a full queue.", count("dropped"));
  e.one("rigd_radio_ack_ratio", "gauge", "Acknowledged transfers over all transfers.", l.value("ack_rate", 0.0));
  e.one("rigd_radio_safelink", "gauge", "1 when the link runs safelink.",
        uint64_t{l.value("safelink", false) ? 1u : 0u});
}

}  // namespace

std::string metrics_text(const ApiContext& ctx) {
  const auto& c = ctx.daemon.counters();
  Exposition e;
  e.one("rigd_pulses_total", "counter", "Raw pulse records received from the kit.", c.pulses);
  e.one("rigd_mocap_samples_total", "counter", "Mocap frames recorded.", c.mocap_samples);
  e.one("rigd_telemetry_samples_total", "counter", "Crazyflie log samples recorded.", c.telemetry_samples);
  e.family("rigd_points_total", "counter", "Sweep points committed, by status.");
  e.sample("rigd_points_total{status=\"done\"}", c.points_done);
  e.sample("rigd_points_total{status=\"failed\"}", c.points_failed);
  e.sample("rigd_points_total{status=\"invalid\"}", c.points_invalid);
  e.one("rigd_runs_started_total", "counter", "Runs started or resumed.", c.runs_started);
  e.one("rigd_estops_total", "counter", "E-stops.", c.estops);
  e.one("rigd_log_dropped_total", "counter", "Log messages dropped because the logging queue was full.",
        static_cast<uint64_t>(log::dropped()));
  e.one("rigd_pulse_pair_rate", "gauge", "Pulse pairs per second over the last point.", c.last_pair_rate);
  e.one("rigd_writer_queue_depth", "gauge", "Jobs waiting for the SQLite writer thread.",
        static_cast<uint64_t>(ctx.daemon.writer().queue_depth()));
  e.one("rigd_writer_queue_max", "gauge", "Deepest the writer queue has been.",
        static_cast<uint64_t>(ctx.daemon.writer().max_queue_depth()));
  e.one("rigd_reader_queue_depth", "gauge", "Queries waiting for a reader thread.",
        static_cast<uint64_t>(ctx.readers.queue_depth()));
  e.one("rigd_sweep_running", "gauge", "1 while a sweep runs.", uint64_t{ctx.daemon.busy() ? 1u : 0u});
  const auto st = ctx.daemon.status();
  e.family("rigd_device_health", "gauge", "Device health: 0 ok, 1 degraded, 2 faulted.");
  for (const auto& [dev, d] : st["devices"].items()) {
    const std::string h = d["health"];
    e.sample("rigd_device_health{device=\"" + dev + "\"}", uint64_t{h == "ok" ? 0u : h == "degraded" ? 1u : 2u});
  }
  radio_series(e, st["devices"]);
  const auto& loop = ctx.daemon.loop_monitor();
  e.family("rigd_io_loop_lateness_seconds", "histogram", "How late the I/O thread ran a timer due every 20 ms.");
  for (std::size_t i = 0; i < loop.buckets().size(); ++i) {
    std::string le = "+Inf";
    if (i < daemon::LoopMonitor::kBuckets.size()) {
      char b[32];
      le.assign(b, std::to_chars(b, b + sizeof b, daemon::LoopMonitor::kBuckets[i]).ptr);
    }
    e.sample("rigd_io_loop_lateness_seconds_bucket{le=\"" + le + "\"}", static_cast<uint64_t>(loop.buckets()[i]));
  }
  e.sample("rigd_io_loop_lateness_seconds_sum", loop.sum_s());
  e.sample("rigd_io_loop_lateness_seconds_count", static_cast<uint64_t>(loop.count()));
  process_series(e);
  if (ctx.server) e.text() += ctx.server->prometheus();
  return std::move(e.text());
}

}  // namespace rig::api
