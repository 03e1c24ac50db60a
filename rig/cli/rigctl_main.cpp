// rigctl: the command line for rigd's REST API (the same routes the web page uses).
//
//   rigctl [--url URL] [--token TOKEN] [--json] COMMAND …
//     status                          rig state, devices and health, the running sweep
//     ports                           USB serial ports on this machine (no rigd needed)
//     sweeps                          sweep files rigd can run by name
//     validate FILE | dry-run FILE    plan a sweep file: problems, duration, changeovers
//     submit FILE|NAME [--operator sim|prompt] [--resume] [--watch]
//     watch                           progress bar and ETA until the running sweep ends
//     pause | resume | abort | estop
//     confirm NAME                    answer the operator prompt (a changeover is done)
//     runs [--sweep S] [--surface S] [--status S] [--outcome O] [--bench B] [--from D] [--to D]
//          [--q TEXT] [--limit N]
//     run ID                          points and the paper's MSE table
//     export ID [--format csv|json|rslog] [-o FILE]
//
// URL: --url, else $RIGD_URL, else http://127.0.0.1:8080. Token (commands that move hardware or
// change data): --token, else $RIGD_TOKEN. Exit status: 0 ok (a watched sweep passed), 1 the
// watched sweep finished with marginal or failed points, 2 error (unreachable, refused, bad usage,
// sweep aborted).

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "rig/http/client.hpp"
#include "rig/transport/port_discovery.hpp"

namespace {

using nlohmann::json;
namespace http = rig::http;

struct Ctx {
  http::Url url;
  std::vector<std::string> auth;
  bool as_json = false;
};

int usage() {
  std::cerr << "usage: rigctl [--url URL] [--token TOKEN] [--json] status|ports|sweeps|validate FILE|dry-run FILE|\n"
               "       submit FILE [--operator sim|prompt] [--resume] [--watch]|watch|pause|resume|abort|estop|\n"
               "       confirm NAME|runs [filters]|run ID|export ID [--format csv|json|rslog] [-o FILE]\n";
  return 2;
}

int error(const std::string& m) {
  std::cerr << "rigctl: " << m << "\n";
  return 2;
}

// One API call; prints the error body's message on failure. nullopt: failed (already reported).
std::optional<json> call(const Ctx& c, const std::string& method, const std::string& target, const json& body = nullptr,
                         int* status = nullptr) {
  auto r = http::request(c.url, method, target, body.is_null() ? "" : body.dump(), c.auth);
  if (!r) {
    std::cerr << "rigctl: " << r.error().message << "\n";
    return std::nullopt;
  }
  if (status) *status = r->status;
  auto j = json::parse(r->body, nullptr, false);
  if (r->status >= 400) {
    std::string msg = j.is_object() && j.contains("error") ? j["error"].value("message", r->body) : r->body;
    if (j.is_object() && j.contains("error") && j["error"].contains("field"))
      msg += " (field '" + j["error"]["field"].get<std::string>() + "')";
    std::cerr << "rigctl: " << method << " " << target << ": HTTP " << r->status << ": " << msg << "\n";
    return std::nullopt;
  }
  if (j.is_discarded()) return json(r->body);
  return j;
}

std::string fmt_s(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char b[32];
  const int t = static_cast<int>(std::lround(s));
  if (t >= 3600)
    std::snprintf(b, sizeof b, "%dh%02dm", t / 3600, t / 60 % 60);
  else
    std::snprintf(b, sizeof b, "%dm%02ds", t / 60, t % 60);
  return b;
}

std::string esc(const std::string& s) {
  std::string o;
  for (char ch : s) {
    if (std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '_' || ch == '.' || ch == '~') {
      o += ch;
    } else {
      char b[4];
      std::snprintf(b, sizeof b, "%%%02X", static_cast<unsigned char>(ch));
      o += b;
    }
  }
  return o;
}

void print_status(const json& st) {
  std::printf("state %s on bench %s%s\n", st.value("state", "?").c_str(), st.value("bench", "?").c_str(),
              st.value("simulated", false) ? " (simulated)" : "");
  for (const auto& [name, d] : st["devices"].items()) {
    std::printf("  %-10s %-12s %-9s %s\n", name.c_str(), d.value("lifecycle", "").c_str(),
                d.value("health", "").c_str(), d.value("reason", "").c_str());
  }
  if (st.contains("run") && st["run"].is_object()) {
    const auto& r = st["run"];
    std::printf("run %lld (%s): point %lld of %lld, %lld done, %lld failed, %lld invalid, ETA %s\n", r.value("id", 0LL),
                r.value("sweep", "").c_str(), r.value("current", 0LL) + 1, r.value("points", 0LL), r.value("done", 0LL),
                r.value("failed", 0LL), r.value("invalid", 0LL), fmt_s(r.value("eta_s", 0.0)).c_str());
    if (!r["prompt"].empty()) {
      std::printf("operator prompt:\n");
      for (const auto& a : r["prompt"]) std::printf("  - %s\n", a.get<std::string>().c_str());
      std::printf("  (rigctl confirm NAME when done)\n");
    }
  }
}

// Follows the event stream until the run ends; returns its exit code (2 if aborted/lost).
int watch(const Ctx& c, int64_t run) {
  int code = 2;
  int64_t total = 0, pos = 0;
  double eta = NAN;
  const bool tty = ::isatty(1);
  auto st = call(c, "GET", "/api/v1/status");
  if (!st) return 2;
  if (st->contains("run") && (*st)["run"].is_object()) {
    if (run == 0) run = (*st)["run"].value("id", 0LL);
    total = (*st)["run"].value("points", 0LL);
    if (!(*st)["run"].value("running", false) && (*st)["run"].value("id", 0LL) == run) {
      std::cerr << "rigctl: run " << run << " is not running\n";
      return 2;
    }
  }
  auto res = http::stream_events(
      c.url, "/api/v1/events", c.auth,
      [&](const std::string& ev, const std::string& data) {
        auto j = json::parse(data, nullptr, false);
        if (j.is_discarded() || ev == "status") return true;
        const auto& d = j["data"];
        if (d.value("run", run) != run) return true;
        if (ev == "progress") {
          total = d.value("points", total);
          pos = d.value("position", pos);
          eta = d.value("eta_s", eta);
          const int width = 30;
          const int fill = total ? static_cast<int>(width * pos / total) : 0;
          std::printf("%s[%s%s] point %lld/%lld  ETA %s%s", tty ? "\r" : "", std::string(fill, '#').c_str(),
                      std::string(width - fill, '.').c_str(), static_cast<long long>(pos + 1),
                      static_cast<long long>(total), fmt_s(eta).c_str(), tty ? "   " : "\n");
          std::fflush(stdout);
        } else if (ev == "point") {
          std::printf("%spoint #%d: %s %s\n", tty ? "\n" : "", d.value("point", -1), d.value("status", "").c_str(),
                      d.value("verdict", d.value("reason", "")).c_str());
        } else if (ev == "prompt") {
          std::printf("%soperator prompt (rigctl confirm NAME):\n", tty ? "\n" : "");
          for (const auto& a : d["actions"]) std::printf("  - %s\n", a.get<std::string>().c_str());
        } else if (ev == "fault") {
          std::printf("%sfault: %s\n", tty ? "\n" : "", d.dump().c_str());
        } else if (ev == "state" && (d.value("event", "") == "finished" || d.value("event", "") == "aborted")) {
          code = d.value("exit_code", 2);
          std::printf("run %lld %s, exit code %d\n", static_cast<long long>(run), d.value("event", "").c_str(), code);
          if (d.contains("table")) {
            for (const auto& [m, by] : d["table"].items()) {
              std::printf("  %-10s", m.c_str());
              for (const auto& [s, v] : by.items())
                std::printf("  %s %.4f", s.c_str(),
                            v.is_object() && v["mse"].is_number() ? v["mse"].get<double>() : NAN);
              std::printf("\n");
            }
          }
          return false;
        }
        std::fflush(stdout);
        return true;
      },
      3600);
  if (!res) return error(res.error().message);
  return code;
}

json read_sweep_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  auto j = json::parse(ss.str(), nullptr, false);
  if (j.is_discarded()) throw std::runtime_error(path + " is not valid JSON");
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  Ctx c;
  std::string url = std::getenv("RIGD_URL") ? std::getenv("RIGD_URL") : "http://127.0.0.1:8080";
  std::string token = std::getenv("RIGD_TOKEN") ? std::getenv("RIGD_TOKEN") : "";
  std::vector<std::string> args;
  std::map<std::string, std::string> flags;
  std::set<std::string> bools;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json" || a == "--watch" || a == "--resume") {
      bools.insert(a);
    } else if (a == "--url" || a == "--token" || a == "-o" || (a.rfind("--", 0) == 0 && a.size() > 2)) {
      if (i + 1 >= argc) return error("option " + a + " needs a value");
      flags[a] = argv[++i];
    } else {
      args.push_back(a);
    }
  }
  if (flags.count("--url")) url = flags["--url"];
  if (flags.count("--token")) token = flags["--token"];
  auto u = http::parse_url(url);
  if (!u) return error("bad --url '" + url + "' (expected http://host:port)");
  c.url = *u;
  c.as_json = bools.count("--json") > 0;
  if (!token.empty()) c.auth.push_back("Authorization: Bearer " + token);
  if (const char* user = std::getenv("USER")) c.auth.push_back(std::string("X-Operator: ") + user);
  if (args.empty()) return usage();
  const std::string cmd = args[0];
  auto out = [&](const json& j) {
    std::cout << j.dump(2) << "\n";
    return 0;
  };
  try {
    if (cmd == "ports") {
      for (const auto& p : rig::transport::list_ports()) {
        std::printf("%-20s %04x:%04x %-22s %s\n", p.path.c_str(), p.vid < 0 ? 0 : p.vid, p.pid < 0 ? 0 : p.pid,
                    p.serial.c_str(), p.description.c_str());
      }
      return 0;
    }
    if (cmd == "status") {
      auto st = call(c, "GET", "/api/v1/status");
      if (!st) return 2;
      if (c.as_json) return out(*st);
      print_status(*st);
      return 0;
    }
    if (cmd == "sweeps") {
      auto r = call(c, "GET", "/api/v1/sweeps");
      if (!r) return 2;
      if (c.as_json) return out(*r);
      for (const auto& s : (*r)["sweeps"])
        std::printf("%-16s %-20s %3lld points  ~%s\n", s.value("file", "").c_str(), s.value("name", "").c_str(),
                    s.value("points", 0LL), fmt_s(s.value("duration_s", 0.0)).c_str());
      return 0;
    }
    if (cmd == "validate" || cmd == "dry-run") {
      if (args.size() < 2) return error(cmd + " needs a sweep file");
      auto r = call(c, "POST", "/api/v1/sweeps/validate", {{"sweep", read_sweep_file(args[1])}});
      if (!r) return 2;
      if (c.as_json || cmd == "dry-run") return out(*r), (*r).value("ok", false) ? 0 : 2;
      std::printf("%s: %s, %zu points, %zu changeovers, about %s\n", args[1].c_str(),
                  (*r).value("ok", false) ? "ok" : "cannot run", (*r)["order"].size(), (*r)["changeovers"].size(),
                  fmt_s((*r).value("duration_s", 0.0)).c_str());
      for (const auto& p : (*r)["problems"]) std::printf("  problem: %s\n", p.get<std::string>().c_str());
      return (*r).value("ok", false) ? 0 : 2;
    }
    if (cmd == "submit") {
      if (args.size() < 2) return error("submit needs a sweep file (or the name of one in rigd's sweeps directory)");
      json body = {{"operator", flags.count("--operator") ? flags["--operator"] : "prompt"},
                   {"resume", bools.count("--resume") > 0}};
      if (args[1].find('/') == std::string::npos && !std::ifstream(args[1]))
        body["file"] = args[1];
      else
        body["sweep"] = read_sweep_file(args[1]);
      auto r = call(c, "POST", "/api/v1/runs", body);
      if (!r) return 2;
      if (!bools.count("--watch"))
        return c.as_json ? out(*r)
                         : (std::printf("run %lld started (%lld points)\n", (*r).value("run", 0LL),
                                        (*r).value("points", 0LL)),
                            0);
      return watch(c, (*r).value("run", 0LL));
    }
    if (cmd == "watch") return watch(c, 0);
    if (cmd == "pause" || cmd == "resume" || cmd == "abort") {
      return call(c, "POST", "/api/v1/sweep/" + cmd, json::object()) ? 0 : 2;
    }
    if (cmd == "estop") return call(c, "POST", "/api/v1/estop", json::object()) ? 0 : 2;
    if (cmd == "confirm") {
      if (args.size() < 2) return error("confirm needs the operator's name");
      return call(c, "POST", "/api/v1/prompt/confirm", {{"who", args[1]}}) ? 0 : 2;
    }
    if (cmd == "runs") {
      std::string q;
      for (const char* k : {"sweep", "surface", "status", "outcome", "bench", "from", "to", "q", "limit", "height"}) {
        if (flags.count(std::string("--") + k))
          q += std::string(q.empty() ? "?" : "&") + k + "=" + esc(flags["--" + std::string(k)]);
      }
      auto r = call(c, "GET", "/api/v1/runs" + q);
      if (!r) return 2;
      if (c.as_json) return out(*r);
      std::printf("%6s  %-20s  %-16s %-8s %-9s %-8s %s\n", "run", "created", "sweep", "bench", "status", "outcome",
                  "points done/failed/invalid");
      for (const auto& x : (*r)["runs"]) {
        std::printf("%6lld  %-20s  %-16s %-8s %-9s %-8s %lld/%lld/%lld\n", x.value("id", 0LL),
                    x.value("created_at", "").c_str(), x.value("sweep_name", "").c_str(),
                    x.value("bench_id", "").c_str(), x.value("status", "").c_str(),
                    x["outcome"].is_string() ? x["outcome"].get<std::string>().c_str() : "-",
                    x.value("points_done", 0LL), x.value("points_failed", 0LL), x.value("points_invalid", 0LL));
      }
      if (!(*r)["next_cursor"].is_null())
        std::printf("(more: --cursor %s)\n", (*r)["next_cursor"].get<std::string>().c_str());
      return 0;
    }
    if (cmd == "run") {
      if (args.size() < 2) return error("run needs a run id");
      auto r = call(c, "GET", "/api/v1/runs/" + esc(args[1]));
      if (!r) return 2;
      if (c.as_json) return out(*r);
      std::printf("run %lld: %s on %s, %s, outcome %s\n", (*r).value("id", 0LL), (*r).value("sweep_name", "").c_str(),
                  (*r).value("bench_id", "").c_str(), (*r).value("status", "").c_str(),
                  (*r)["outcome"].is_string() ? (*r)["outcome"].get<std::string>().c_str() : "-");
      for (const auto& p : (*r)["points"]) {
        const auto& pa = p["params"];
        std::printf("  #%-3lld %-7s %.2f m %.2f m/s thrust %.2f  %-7s", p.value("idx", 0LL),
                    pa.value("surface", "").c_str(), pa.value("height_m", 0.0), pa.value("speed_mps", 0.0),
                    pa.value("thrust", 0.0), p.value("status", "").c_str());
        for (const char* m : {"paper", "batrig", "flow", "onboard"}) {
          if (p["metrics"].contains(m) && p["metrics"][m]["mse"].is_number())
            std::printf("  %s %.4f", m, p["metrics"][m]["mse"].get<double>());
        }
        std::printf("\n");
      }
      std::printf("MSE (m/s)^2 per method and surface\n");
      for (const auto& [m, by] : (*r)["summary"].items()) {
        std::printf("  %-10s", m.c_str());
        for (const auto& [s, v] : by.items()) std::printf("  %s %.4f", s.c_str(), v.value("mse", NAN));
        std::printf("\n");
      }
      return 0;
    }
    if (cmd == "export") {
      if (args.size() < 2) return error("export needs a run id");
      const std::string fmt = flags.count("--format") ? flags["--format"] : "csv";
      auto r =
          http::request(c.url, "GET", "/api/v1/runs/" + esc(args[1]) + "/export?format=" + esc(fmt), "", c.auth, 300);
      if (!r) return error(r.error().message);
      if (r->status != 200) return error("export: HTTP " + std::to_string(r->status) + ": " + r->body);
      if (flags.count("-o")) {
        std::ofstream f(flags["-o"], std::ios::binary);
        f << r->body;
        if (!f) return error("cannot write " + flags["-o"]);
        std::fprintf(stderr, "wrote %zu bytes to %s\n", r->body.size(), flags["-o"].c_str());
      } else {
        std::cout << r->body;
      }
      return 0;
    }
  } catch (const std::exception& e) {
    return error(e.what());
  }
  return usage();
}
