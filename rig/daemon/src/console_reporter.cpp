#include "rig/daemon/console_reporter.hpp"

#include <cmath>
#include <set>

namespace rig::daemon {

void ConsoleReporter::on_event(const Event& e) {
  const auto& d = e.data;
  if (e.kind == "state") on_state(d);
  if (e.kind == "point") on_point(d);
  if (e.kind == "fault") on_fault(d);
  if (e.kind == "changeover") {
    for (const auto& a : d["actions"]) std::fprintf(out_, "  changeover: %s\n", a.get<std::string>().c_str());
  }
  if (e.kind == "prompt")
    std::fprintf(out_, "  waiting for the operator: confirm on the web page or with rigctl confirm NAME\n");
  if (e.kind == "progress" && d.contains("spec")) {
    const auto& p = d["spec"];
    std::fprintf(out_, "point %zu/%zu (#%d): %s, %.2f m, %.2f m/s, thrust %.2f ...\n",
                 d["position"].get<std::size_t>() + 1, d["points"].get<std::size_t>(), d["point"].get<int>(),
                 p.value("surface", "?").c_str(), p.value("height_m", 0.0), p.value("speed_mps", 0.0),
                 p.value("thrust", 0.0));
  }
  std::fflush(out_);
}

void ConsoleReporter::on_state(const nlohmann::json& d) {
  const std::string ev = d.value("event", "");
  if (ev == "started" || (ev == "resumed" && d.contains("run"))) {
    std::fprintf(out_, "run %lld", static_cast<long long>(d["run"].get<int64_t>()));
    if (ev == "resumed")
      std::fprintf(out_, " resumed: %zu points already committed", d.value("already_done", std::size_t{0}));
    std::fprintf(out_, "\n");
  }
  if (ev == "paused_after_fault") {
    std::fprintf(out_, d.value("resumable_here", false)
                           ? "  paused after the fault (on_fault: pause): resume continues, abort ends\n"
                           : "  paused after the fault (on_fault: pause): rigd --resume continues the run\n");
  }
  if ((ev == "finished" || ev == "aborted") && d.contains("table")) {
    print_table(out_, d["table"]);
    std::fprintf(out_, "results in %s (run %lld)\n", db_path_.c_str(), static_cast<long long>(d.value("run", 0)));
  }
}

void ConsoleReporter::on_point(const nlohmann::json& d) {
  const std::string status = d.value("status", "");
  if (status != "done" && status != "invalid") return;
  const auto host = d.value("host", nlohmann::json::object());
  std::fprintf(out_,
               "  timing: %.1f pairs/s (kit min gap %u us), daemon overhead %.0f ms, writer queue max %zu, "
               "I/O stall max %.0f ms\n",
               d.value("pair_rate", 0.0), d.value("kit_min_gap_us", 0u), d.value("overhead_ms", 0.0),
               d.value("writer_queue_max", std::size_t{0}), host.value("io_stall_max_ms", 0.0));
  const auto& m = d["mse"];
  auto mse = [&](const char* k) { return m.contains(k) && m[k].is_number() ? m[k].get<double>() : NAN; };
  std::fprintf(
      out_, "  %zu pulses, %zu mocap, %zu telemetry | MSE batrig %.4f, paper %.4f, flow %.4f, onboard %.4f -> %s\n",
      d.value("pulses", std::size_t{0}), d.value("mocap", std::size_t{0}), d.value("telemetry", std::size_t{0}),
      mse("batrig"), mse("paper"), mse("flow"), mse("onboard"), d.value("verdict", "").c_str());
  for (const auto& n : d.value("notes", nlohmann::json::array()))
    std::fprintf(out_, "  note: %s\n", n.get<std::string>().c_str());
  if (status == "invalid") std::fprintf(out_, "  point invalid (not graded): %s\n", d.value("reason", "").c_str());
}

// A point's failure carries "point" (no "device"); a device's recovery "device"; a run-level
// error only "error" (logged, not printed here).
void ConsoleReporter::on_fault(const nlohmann::json& d) {
  const std::string err = d.value("error", "");
  if (d.contains("device") && d.contains("retrying_s")) {
    std::fprintf(out_, "  %s: %s; retrying for %.0f s\n", d["device"].get<std::string>().c_str(), err.c_str(),
                 d["retrying_s"].get<double>());
  } else if (d.contains("point") && !d.contains("device") && !err.empty()) {
    std::fprintf(out_, "  point failed: %s\n", err.c_str());
  }
}

void ConsoleReporter::print_table(std::FILE* out, const nlohmann::json& summary) {
  std::fprintf(out, "\nMSE (m/s)^2 per method and surface (mean over points)\n  %-12s", "method");
  std::set<std::string> surfaces;
  for (const auto& [m, by] : summary.items())
    for (const auto& [s, v] : by.items()) surfaces.insert(s);
  for (const auto& s : surfaces) std::fprintf(out, " %12s", s.c_str());
  std::fprintf(out, "\n");
  for (const char* m : {"paper", "batrig", "flow", "onboard"}) {
    std::fprintf(out, "  %-12s", m);
    for (const auto& s : surfaces) {
      const bool has = summary.contains(m) && summary[m].contains(s) && summary[m][s]["mse"].is_number();
      std::fprintf(out, " %12.4f", has ? summary[m][s]["mse"].get<double>() : NAN);
    }
    std::fprintf(out, "\n");
  }
}

}  // namespace rig::daemon
