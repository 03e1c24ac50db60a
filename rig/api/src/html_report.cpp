#include "html_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "markup.hpp"
#include "rig/api/queries.hpp"

namespace rig::api {
namespace {

using nlohmann::json;

const std::vector<std::pair<std::string, std::string>> kMethods = {
    {"truth", "#000000"}, {"paper", "#d1495b"}, {"batrig", "#00798c"}, {"flow", "#edae49"}, {"onboard", "#66a182"}};

std::string esc(const std::string& s) {
  return xml_escape(s);
}

std::string text(const json& j, const char* k) {
  return field_text(j, k, "—");
}

std::string num(double v, const char* f = "%.4f") {
  return number_text(v, f, "—");
}

std::string number_of(const json& j, const char* k, const char* f = "%.4f") {
  return j.is_object() && j.contains(k) && j[k].is_number() ? num(j[k].get<double>(), f) : "—";
}

// Velocity over time of one point as an inline SVG: the scored series on shared axes.
std::string velocity_svg(const json& series) {
  constexpr double W = 640, H = 180, L = 44, R = 8, T = 8, B = 22;
  double t0 = INFINITY, t1 = -INFINITY, v0 = INFINITY, v1 = -INFINITY;
  for (const auto& [name, colour] : kMethods) {
    if (!series.contains(name)) continue;
    for (double t : series[name]["t"]) t0 = std::min(t0, t), t1 = std::max(t1, t);
    for (const auto& v : series[name]["v"])
      if (v.is_number()) v0 = std::min(v0, v.get<double>()), v1 = std::max(v1, v.get<double>());
  }
  if (!(t1 > t0) || !(v1 > v0)) return "<p>no series</p>";
  auto x = [&](double t) { return L + (t - t0) / (t1 - t0) * (W - L - R); };
  auto y = [&](double v) { return T + (v1 - v) / (v1 - v0) * (H - T - B); };
  std::string s =
      "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" viewBox=\"0 0 640 180\" width=\"640\" height=\"180\" "
      "role=\"img\">";
  s += "<rect x=\"44\" y=\"8\" width=\"588\" height=\"150\" fill=\"none\" stroke=\"#d9dde3\"/>";
  if (v0 < 0 && v1 > 0)
    s += "<line x1=\"44\" x2=\"632\" y1=\"" + num(y(0), "%.1f") + "\" y2=\"" + num(y(0), "%.1f") +
         "\" stroke=\"#d9dde3\"/>";
  s += "<text x=\"40\" y=\"16\" text-anchor=\"end\">" + num(v1, "%.2f") + "</text>";
  s += "<text x=\"40\" y=\"158\" text-anchor=\"end\">" + num(v0, "%.2f") + "</text>";
  s += "<text x=\"44\" y=\"174\">" + num(t0, "%.1f") + " s</text>";
  s += "<text x=\"632\" y=\"174\" text-anchor=\"end\">" + num(t1, "%.1f") + " s (m/s over time)</text>";
  for (const auto& [name, colour] : kMethods) {
    if (!series.contains(name)) continue;
    const auto& ts = series[name]["t"];
    const auto& vs = series[name]["v"];
    std::string pts;
    for (std::size_t i = 0; i < ts.size() && i < vs.size(); ++i) {
      if (!vs[i].is_number()) continue;
      pts += num(x(ts[i].get<double>()), "%.1f") + "," + num(y(vs[i].get<double>()), "%.1f") + " ";
    }
    s += "<polyline class=\"" + name + "\" fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"" +
         (name == "truth" ? "2" : "1") + "\" points=\"" + pts + "\"/>";
  }
  return s + "</svg>";
}

std::string legend() {
  std::string s = "<p class=\"legend\">";
  for (const auto& [name, colour] : kMethods)
    s += "<span style=\"color:" + std::string(colour) + "\">&#9632; " + name + "</span> ";
  return s + "</p>";
}

std::string summary_table(const json& summary) {
  std::vector<std::string> surfaces;
  for (const auto& [m, by] : summary.items())
    for (const auto& [s, v] : by.items())
      if (std::find(surfaces.begin(), surfaces.end(), s) == surfaces.end()) surfaces.push_back(s);
  std::sort(surfaces.begin(), surfaces.end());
  std::string h = "<table><tr><th>method</th>";
  for (const auto& s : surfaces) h += "<th>" + esc(s) + "</th>";
  h += "</tr>";
  for (const auto& [m, by] : summary.items()) {
    h += "<tr><td>" + esc(m) + "</td>";
    for (const auto& s : surfaces)
      h += "<td class=\"num\">" + (by.contains(s) ? number_of(by[s], "mse") : "—") + "</td>";
    h += "</tr>";
  }
  return h + "</table>";
}

std::string point_section(storage::Db& db, const json& p) {
  const json& prm = p.value("params", json::object());
  std::string h = "<section class=\"point\"><h3>Point " + text(p, "idx") + ": " + esc(text(prm, "surface")) + ", " +
                  number_of(prm, "height_m", "%.2f") + " m, " + number_of(prm, "speed_mps", "%.2f") + " m/s, thrust " +
                  number_of(prm, "thrust", "%.2f") + " — <span class=\"" + esc(text(p, "status")) + "\">" +
                  esc(text(p, "status")) + "</span> " + esc(text(p, "outcome")) + "</h3>";
  if (p.contains("reason") && p["reason"].is_string() && !p["reason"].get<std::string>().empty())
    h += "<p>" + esc(p["reason"].get<std::string>()) + "</p>";
  h += "<table><tr><th>method</th><th>MSE</th><th>bias</th><th>std</th><th>pairs</th><th>rejected</th><th>verdict</"
       "th></tr>";
  const json metrics = p.value("metrics", json::object());  // named: items() of a temporary dangles
  for (const auto& [m, x] : metrics.items())
    h += "<tr><td>" + esc(m) + "</td><td class=\"num\">" + number_of(x, "mse") + "</td><td class=\"num\">" +
         number_of(x, "bias") + "</td><td class=\"num\">" + number_of(x, "std") + "</td><td class=\"num\">" +
         text(x, "n") + "</td><td class=\"num\">" + text(x, "rejected") + "</td><td>" + esc(text(x, "verdict")) +
         "</td></tr>";
  h += "</table>";
  if (p.value("status", "") == "done" || p.value("status", "") == "invalid")
    h +=
        velocity_svg(point_series(db, p["id"].get<int64_t>(), {{"max_points", "400"}}).value("series", json::object()));
  return h + "</section>";
}

}  // namespace

std::string html_report(storage::Db& db, int64_t run) {
  const json r = get_run(db, run);
  const json& prov = r.value("provenance", json::object());
  const json cal = prov.value("calibration", json());
  std::string h =
      "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\"><head><meta "
      "charset=\"utf-8\"/><title>batrig run " +
      text(r, "id") +
      "</title><style>body{font:14px system-ui,sans-serif;margin:1.5em;color:#1d2430}table{border-collapse:collapse;"
      "margin:.5em 0}th,td{padding:.15em .6em;border-bottom:1px solid #d9dde3;text-align:left}td.num{text-align:right;"
      "font-variant-numeric:tabular-nums}.failed,.fail{color:#b3261e}.done,.pass{color:#1d7f3c}.marginal{color:#b8860b}"
      "svg text{font-size:10px;fill:#6b7480}section.point{margin-top:1.2em}</style></head><body>\n";
  h += "<h1>Run " + text(r, "id") + ": " + esc(text(r, "sweep_name")) + " on " + esc(text(r, "bench_id")) + "</h1>\n";
  h += "<p>status <b>" + esc(text(r, "status")) + "</b>, outcome <b class=\"" + esc(text(r, "outcome")) + "\">" +
       esc(text(r, "outcome")) + "</b>; created " + esc(text(r, "created_at")) + ", finished " +
       esc(text(r, "finished_at")) + "; batrig " + esc(text(prov, "batrig")) + "; calibration " +
       (cal.is_object() ? text(cal, "id") + " (" + esc(text(cal, "hash")).substr(0, 12) + ")" : "none") + "</p>\n";
  h += "<h2>MSE (m/s)² per method and surface</h2>\n" + summary_table(r.value("summary", json::object())) + "\n";
  h += "<h2>Points</h2>\n" + legend() + "\n";
  for (const auto& p : r.value("points", json::array())) h += point_section(db, p) + "\n";
  return h + "</body></html>\n";
}

}  // namespace rig::api
