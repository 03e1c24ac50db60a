#include "junit.hpp"

#include "markup.hpp"

#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <vector>

namespace rig::api {
namespace {

using nlohmann::json;

std::string num(double v, const char* fmt = "%.6g") {
  return number_text(v, fmt, "nan");
}

std::string text(const json& j, const char* k) {
  return field_text(j, k, "");
}

/// Seconds between two stored ISO 8601 UTC stamps ("2026-12-18T10:00:00Z"); 0 when unknown.
double seconds_between(const std::string& a, const std::string& b) {
  auto parse = [](const std::string& s) -> double {
    std::tm tm{};
    if (s.size() < 19 || !strptime(s.c_str(), "%Y-%m-%dT%H:%M:%S", &tm)) return NAN;
    return static_cast<double>(timegm(&tm));
  };
  const double d = parse(b) - parse(a);
  return std::isfinite(d) && d > 0 ? d : 0;
}

struct Case {
  std::string name, classname, body;
  double time_s = 0;
  bool failure = false, error = false, skipped = false;
};

std::string value_text(const json& v) {
  return v.is_number_float() ? num(v.get<double>()) : v.is_string() ? v.get<std::string>() : v.dump();
}

// A case's metrics as name=value lines in its <system-out>: the strict schema (protocols/junit.xsd)
// allows no <properties> in a <testcase>, and Jenkins and GitLab show a case's output beside it.
std::string metrics_out(const json& metrics) {
  std::string o = "      <system-out>";
  for (const auto& [k, v] : metrics.items())
    if (!v.is_null()) o += xml_escape(k + "=" + value_text(v)) + "\n";
  return o + "</system-out>\n";
}

// The suite's context: which run, sweep and bench, and the surface and height of its points.
std::string suite_properties(const json& run, const json& params) {
  const std::vector<std::pair<std::string, std::string>> props = {
      {"run", text(run, "id")},
      {"sweep", text(run, "sweep_name")},
      {"bench", text(run, "bench_id")},
      {"surface", text(params, "surface")},
      {"height_m", num(params.value("height_m", NAN), "%.3f")}};
  std::string o = "    <properties>\n";
  for (const auto& [k, v] : props)
    o += "      <property name=\"" + xml_escape(k) + "\" value=\"" + xml_escape(v) + "\"/>\n";
  return o + "    </properties>\n";
}

/// The sweep's limits for a method, as "mse pass 0.01, marginal 0.05; ..." for a failure message.
std::string limits_of(const json& run, const std::string& method) {
  const json lim =
      run.contains("sweep") && run["sweep"].is_object() ? run["sweep"].value("limits", json::object()) : json::object();
  if (!lim.contains(method)) return "";
  std::string o;
  for (const auto& [metric, l] : lim[method].items())
    o += (o.empty() ? "" : "; ") + metric + " pass " + text(l, "pass") + ", marginal " + text(l, "marginal");
  return " (limits: " + o + ")";
}

std::vector<Case> point_cases(const json& run, const json& p, const std::string& suite) {
  const json& prm = p.value("params", json::object());
  const std::string point = "point " + text(p, "idx") + " (" + num(prm.value("speed_mps", NAN), "%.2f") +
                            " m/s, thrust " + num(prm.value("thrust", NAN), "%.2f") + ", repeat " +
                            text(prm, "repeat") + ")";
  const std::string status = text(p, "status"), reason = xml_escape(text(p, "reason"));
  const double t = seconds_between(text(p, "started_at"), text(p, "finished_at"));
  std::vector<Case> out;
  const json metrics = p.value("metrics", json::object());
  if (status != "done" || metrics.empty()) {  // no graded methods: one case for the point
    Case c{point, suite, "", t};
    if (status == "failed") {
      c.error = true;
      c.body = "      <error type=\"device\" message=\"" + reason + "\"/>\n";
    } else if (status != "done") {
      c.skipped = true;
      c.body = "      <skipped message=\"" + xml_escape(status) + ": " + reason + "\"/>\n";
    }
    out.push_back(c);
    return out;
  }
  for (const auto& [method, m] : metrics.items()) {
    Case c{point + " " + method, suite, "", t / static_cast<double>(metrics.size())};
    const std::string verdict = text(m, "verdict");
    if (!verdict.empty() && verdict != "pass") {
      c.failure = true;
      c.body += "      <failure type=\"limit\" message=\"" +
                xml_escape(method + " graded " + verdict + ": MSE " + num(m.value("mse", NAN)) + " (m/s)^2, " +
                           text(m, "rejected") + " of " + num(m.value("n", 0.0) + m.value("rejected", 0.0)) +
                           " pairs rejected" + limits_of(run, method)) +
                "\"/>\n";
    }
    c.body += metrics_out(m);
    out.push_back(c);
  }
  return out;
}

}  // namespace

std::string junit_report(const json& run) {
  // Suites in the order their first point ran: surface, then height.
  std::vector<std::string> order;
  std::map<std::string, std::vector<Case>> suites;
  std::map<std::string, json> suite_params;
  for (const auto& p : run.value("points", json::array())) {
    const json& prm = p.value("params", json::object());
    const std::string suite = text(prm, "surface") + " " + num(prm.value("height_m", NAN), "%.2f") + " m";
    if (!suites.count(suite)) {
      order.push_back(suite);
      suite_params[suite] = prm;
    }
    for (auto& c : point_cases(run, p, suite)) suites[suite].push_back(std::move(c));
  }
  int tests = 0, failures = 0, errors = 0;
  double time = 0;
  std::string body;
  const std::string sweep = text(run, "sweep_name");
  for (const auto& name : order) {
    int f = 0, e = 0, s = 0;
    double t = 0;
    std::string cases;
    for (const auto& c : suites[name]) {
      f += c.failure;
      e += c.error;
      s += c.skipped;
      t += c.time_s;
      cases += "    <testcase classname=\"" + xml_escape(sweep + "." + c.classname) + "\" name=\"" +
               xml_escape(c.name) + "\" time=\"" + num(c.time_s, "%.3f") + "\"" +
               (c.body.empty() ? "/>\n" : ">\n" + c.body + "    </testcase>\n");
    }
    const int n = static_cast<int>(suites[name].size());
    body += "  <testsuite name=\"" + xml_escape(name) + "\" tests=\"" + std::to_string(n) + "\" failures=\"" +
            std::to_string(f) + "\" errors=\"" + std::to_string(e) + "\" skipped=\"" + std::to_string(s) +
            "\" time=\"" + num(t, "%.3f") + "\" timestamp=\"" + xml_escape(text(run, "created_at")) + "\">\n" +
            suite_properties(run, suite_params[name]) + cases + "  </testsuite>\n";
    tests += n;
    failures += f;
    errors += e;
    time += t;
  }
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"" +
         xml_escape("run " + text(run, "id") + ": " + sweep + " on " + text(run, "bench_id")) + "\" tests=\"" +
         std::to_string(tests) + "\" failures=\"" + std::to_string(failures) + "\" errors=\"" + std::to_string(errors) +
         "\" time=\"" + num(time, "%.3f") + "\">\n" + body + "</testsuites>\n";
}

}  // namespace rig::api
