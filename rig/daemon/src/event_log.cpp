#include "rig/daemon/event_log.hpp"

#include <cmath>

#include "rig/log/log.hpp"

namespace rig::daemon {
namespace {

std::string str(const nlohmann::json& d, const char* k) {
  if (!d.contains(k)) return "";
  return d[k].is_string() ? d[k].get<std::string>() : d[k].dump();
}

void log_state(spdlog::logger& l, const nlohmann::json& d) {
  const std::string ev = str(d, "event");
  if (ev.empty()) return l.debug("state: {}", d.dump());
  if (ev == "finished" || ev == "aborted") {
    return l.info("run {} {} (exit code {})", str(d, "run"), ev, str(d, "exit_code"));
  }
  if (ev == "devices_failed") return l.error("devices not up: {}", str(d, "error"));
  if (ev == "stopping") {
    const std::string why = str(d, "why");
    return l.log(why == "shutdown" ? spdlog::level::info : spdlog::level::warn, "{}: feed hold, motors off", why);
  }
  if (ev == "paused_after_fault") return l.warn("run paused after a fault");
  l.info("{}{}{}", ev, d.contains("run") ? ": run " : "", str(d, "run"));
}

void log_point(spdlog::logger& l, const nlohmann::json& d) {
  const std::string status = str(d, "status");
  if (status == "done") {
    const bool has = d.contains("mse") && d["mse"].contains("batrig") && d["mse"]["batrig"].is_number();
    return l.info("run {} point {}: {}, MSE batrig {:.4f} (m/s)^2", str(d, "run"), str(d, "point"), str(d, "verdict"),
                  has ? d["mse"]["batrig"].get<double>() : NAN);
  }
  if (status == "failed" || status == "not_stored") {
    return l.error("run {} point {} {}: {}", str(d, "run"), str(d, "point"), status, str(d, "reason"));
  }
  l.info("run {} point {} {}: {}", str(d, "run"), str(d, "point"), status, str(d, "reason"));
}

void log_fault(spdlog::logger& l, const nlohmann::json& d) {
  const std::string where = d.contains("device")  ? str(d, "device")
                            : d.contains("point") ? "point " + str(d, "point")
                                                  : "run";
  if (d.contains("recover")) return l.info("{}: recovery: {}", where, str(d, "recover"));
  if (d.contains("retrying_s"))
    return l.warn("{}: {}; retrying for {} s", where, str(d, "error"), str(d, "retrying_s"));
  l.warn("{}: {}", where, str(d, "error"));
}

}  // namespace

void log_event(const Event& e) {
  const auto logger = log::get("rigd");  // not cached: setup() may replace it
  spdlog::logger& l = *logger;
  const auto& d = e.data;
  if (e.kind == "state") return log_state(l, d);
  if (e.kind == "point") return log_point(l, d);
  if (e.kind == "fault") return log_fault(l, d);
  if (e.kind == "command" || e.kind == "operator") return l.info("{} by {}: {}", e.kind, e.who, d.dump());
  if (e.kind == "prompt" || e.kind == "changeover") return l.info("{}: {}", e.kind, str(d, "actions"));
  l.debug("{}: {}", e.kind, d.dump());
}

}  // namespace rig::daemon
