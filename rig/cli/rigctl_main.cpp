// rigctl: the command line for rigd's REST API (the same routes the web page uses).
//
// Commands and options: class Cli below (rigctl --help, rigctl COMMAND --help). Exit status: 0 ok (a watched sweep
// passed), 1 a watched sweep finished with marginal, failed or invalid points, 2 bad usage, 3 rigd unreachable, 4
// refused by rigd (an HTTP error), 5 a watched sweep aborted or ended in error.

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <variant>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "rig/core/token_file.hpp"
#include "rig/devices/radio_dongle.hpp"
#include "rig/http/client.hpp"
#include "rig/transport/port_discovery.hpp"
#include "rig/version.hpp"

namespace {

using nlohmann::json;
namespace http = rig::http;

enum Exit { kOk = 0, kMissedLimits = 1, kUsage = 2, kUnreachable = 3, kRefused = 4, kAborted = 5 };

struct Ctx {
  http::Url url;
  std::vector<std::string> auth;
  bool as_json = false;
  mutable int failure = kRefused;  ///< why the last call() failed: kUnreachable or kRefused
};

const char* kExitStatus =
    "exit status: 0 ok, 1 a watched sweep missed its limits, 2 bad usage, 3 rigd unreachable,\n"
    "             4 refused by rigd, 5 a watched sweep aborted";

int error(const std::string& m, int code = kUsage) {
  std::cerr << "rigctl: " << m << "\n";
  return code;
}

// One API call; prints the error body's message on failure. nullopt: failed (already reported).
std::optional<json> call(const Ctx& c, const std::string& method, const std::string& target, const json& body = nullptr,
                         int* status = nullptr) {
  auto r = http::request(c.url, method, target, body.is_null() ? "" : body.dump(), c.auth);
  if (!r) {
    std::cerr << "rigctl: " << r.error().message << "\n";
    c.failure = kUnreachable;
    return std::nullopt;
  }
  c.failure = kRefused;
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

// A run that ended before we could follow it (it was quick, or the host slow): its stored
// status and outcome give the exit code a watcher would have had.
// nullopt: the stored run is not final yet (its end is being committed; the stream will say).
std::optional<int> ended(const Ctx& c, int64_t run) {
  auto r = call(c, "GET", "/api/v1/runs/" + std::to_string(run));
  if (!r) return c.failure;
  const std::string status = (*r).value("status", "");
  if (status == "running") return std::nullopt;
  const std::string outcome = (*r)["outcome"].is_string() ? (*r)["outcome"].get<std::string>() : "";
  std::printf("run %lld %s (outcome %s)\n", static_cast<long long>(run), status.c_str(),
              outcome.empty() ? "-" : outcome.c_str());
  if (status != "finished") return kAborted;
  return outcome == "pass" ? kOk : kMissedLimits;
}

// Follows the event stream until the run ends; returns its exit code (kAborted if it was
// aborted or ended in error).
int watch(const Ctx& c, int64_t run) {
  int code = kAborted;
  int64_t total = 0, pos = 0;
  double eta = NAN;
  const bool tty = ::isatty(1);
  auto st = call(c, "GET", "/api/v1/status");
  if (!st) return c.failure;
  if (st->contains("run") && (*st)["run"].is_object()) {
    if (run == 0) run = (*st)["run"].value("id", 0LL);
    total = (*st)["run"].value("points", 0LL);
    if (!(*st)["run"].value("running", false) && (*st)["run"].value("id", 0LL) == run)
      if (const auto final_code = ended(c, run)) return *final_code;
  }
  // Nothing ran since rigd started and none was named: there is nothing to follow (a nightly
  // job must not hang here).
  if (run == 0) return error("no sweep has run since rigd started: nothing to watch", kRefused);
  auto res = http::stream_events(
      c.url, "/api/v1/events", c.auth,
      [&](const std::string& ev, const std::string& data) {
        auto j = json::parse(data, nullptr, false);
        if (j.is_discarded() || ev == "status") return true;
        const auto& d = j["data"];
        if (d.value("run", run) != run) return true;
        const bool ended = ev == "state" && (d.value("event", "") == "finished" || d.value("event", "") == "aborted");
        if (ended)
          code = d.value("event", "") == "aborted" || d.value("exit_code", 2) >= 2 ? kAborted : d.value("exit_code", 2);
        if (c.as_json) {  // NDJSON: one event per line
          std::cout << json{{"event", ev}, {"data", d}}.dump() << "\n" << std::flush;
          return !ended;
        }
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
        } else if (ended) {
          std::printf("run %lld %s, exit code %d\n", static_cast<long long>(run), d.value("event", "").c_str(),
                      d.value("exit_code", 2));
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
  if (!res) return error(res.error().message, kUnreachable);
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

/// The parsed command line: the command and its argument, and the options given (by their
/// first name: "--sweep", "-o"), valued or flags.
struct Args {
  std::vector<std::string> words;
  std::map<std::string, std::string> flags;
  std::set<std::string> bools;
};

int print(const json& j) {
  std::cout << j.dump(2) << "\n";
  return kOk;
}

// Serial ports (stand, kit) and the libusb devices a radio:// link opens (Crazyradio, Crazyflie).
int ports(const Ctx& c) {
  json all = json::array();
  for (const auto& p : rig::transport::list_ports()) {
    if (c.as_json) {
      all.push_back({{"path", p.path},
                     {"transport", p.transport},
                     {"vid", p.vid},
                     {"pid", p.pid},
                     {"serial", p.serial},
                     {"description", p.description}});
      continue;
    }
    std::printf("%-20s %04x:%04x %-22s %s\n", p.path.c_str(), p.vid < 0 ? 0 : p.vid, p.pid < 0 ? 0 : p.pid,
                p.serial.c_str(), p.description.c_str());
  }
  for (const auto& u : rig::devices::list_usb_radio_devices()) {
    char path[32], what[96];
    std::snprintf(path, sizeof path, "usb:%03d:%03d", u.bus, u.address);
    std::snprintf(what, sizeof what, "%s %x.%02x%s", u.kind.c_str(), u.bcd_device >> 8, u.bcd_device & 0xFF,
                  u.serial.empty() ? " (no access to read its serial: udev rules?)" : "");
    if (c.as_json) {
      all.push_back({{"path", path},
                     {"transport", "libusb"},
                     {"vid", u.vid},
                     {"pid", u.pid},
                     {"serial", u.serial},
                     {"description", what}});
      continue;
    }
    std::printf("%-20s %04x:%04x %-22s %s\n", path, u.vid, u.pid, u.serial.c_str(), what);
  }
  return c.as_json ? print(all) : kOk;
}

void print_runs(const json& runs) {
  for (const auto& x : runs) {
    std::printf("%6lld  %-20s  %-16s %-8s %-9s %-8s %lld/%lld/%lld\n", x.value("id", 0LL),
                x.value("created_at", "").c_str(), x.value("sweep_name", "").c_str(), x.value("bench_id", "").c_str(),
                x.value("status", "").c_str(), x["outcome"].is_string() ? x["outcome"].get<std::string>().c_str() : "-",
                x.value("points_done", 0LL), x.value("points_failed", 0LL), x.value("points_invalid", 0LL));
  }
}

// A page of runs (from --cursor), or with --all every page in turn.
int runs(const Ctx& c, const Args& a) {
  std::string q;
  for (const char* k : {"sweep", "surface", "status", "outcome", "bench", "from", "to", "q", "limit", "height"}) {
    if (a.flags.count(std::string("--") + k))
      q += std::string(q.empty() ? "?" : "&") + k + "=" + esc(a.flags.at("--" + std::string(k)));
  }
  const bool all = a.bools.count("--all") > 0;
  std::string cursor = a.flags.count("--cursor") ? a.flags.at("--cursor") : "";
  json collected = json::array();
  if (!c.as_json)
    std::printf("%6s  %-20s  %-16s %-8s %-9s %-8s %s\n", "run", "created", "sweep", "bench", "status", "outcome",
                "points done/failed/invalid");
  for (;;) {
    const std::string page = cursor.empty() ? q : q + (q.empty() ? "?" : "&") + "cursor=" + esc(cursor);
    auto r = call(c, "GET", "/api/v1/runs" + page);
    if (!r) return c.failure;
    for (const auto& x : (*r)["runs"]) collected.push_back(x);
    if (!c.as_json) print_runs((*r)["runs"]);
    const json next = (*r)["next_cursor"];
    if (!all || next.is_null()) {
      if (c.as_json) return print({{"runs", collected}, {"next_cursor", all ? json(nullptr) : next}});
      if (!next.is_null()) std::printf("(more: --cursor %s, or --all)\n", next.get<std::string>().c_str());
      return kOk;
    }
    cursor = next.get<std::string>();
  }
}

int show_run(const Ctx& c, const std::string& id) {
  auto r = call(c, "GET", "/api/v1/runs/" + esc(id));
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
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
    for (const auto& [sf, v] : by.items()) std::printf("  %s %.4f", sf.c_str(), v.value("mse", NAN));
    std::printf("\n");
  }
  return kOk;
}

// Streams the export to stdout or to FILE (through FILE.part, renamed once complete, so a file
// of that name is always a whole export).
int export_run(const Ctx& c, const Args& a) {
  const std::string fmt = a.flags.count("--format") ? a.flags.at("--format") : "csv";
  const bool to_file = a.flags.count("-o") > 0;
  const std::string path = to_file ? a.flags.at("-o") : "", part = path + ".part";
  std::ofstream f;
  if (to_file) {
    f.open(part, std::ios::binary | std::ios::trunc);
    if (!f) return error("cannot write " + part, kUsage);
  }
  std::ostream& out = to_file ? static_cast<std::ostream&>(f) : std::cout;
  std::size_t bytes = 0;
  auto r = http::download(c.url, "/api/v1/runs/" + esc(a.words[1]) + "/export?format=" + esc(fmt), c.auth,
                          [&](std::string_view b) {
                            out.write(b.data(), static_cast<std::streamsize>(b.size()));
                            bytes += b.size();
                            return static_cast<bool>(out);
                          });
  if (to_file) f.close();  // the last bytes reach the file here: check after, not before
  const bool written = to_file ? !f.fail() : static_cast<bool>(std::cout);
  auto give_up = [&](const std::string& why, int code) {
    if (to_file) std::remove(part.c_str());
    return error(why, code);
  };
  if (!r) return give_up(r.error().message + (to_file ? " (no file written)" : ""), kUnreachable);
  if (r->status != 200) {
    auto j = json::parse(r->body, nullptr, false);
    const std::string msg = j.is_object() && j.contains("error") ? j["error"].value("message", r->body) : r->body;
    return give_up("export: HTTP " + std::to_string(r->status) + ": " + msg, kRefused);
  }
  if (!written) return give_up("cannot write " + (to_file ? part : std::string("stdout")), kUsage);
  if (!to_file) return kOk;
  if (std::rename(part.c_str(), path.c_str()) != 0) return give_up("cannot rename " + part + " to " + path, kUsage);
  std::fprintf(stderr, "wrote %zu bytes to %s\n", bytes, path.c_str());
  return kOk;
}

int validate(const Ctx& c, const std::string& cmd, const std::string& file) {
  auto r = call(c, "POST", "/api/v1/sweeps/validate", {{"sweep", read_sweep_file(file)}});
  if (!r) return c.failure;
  const int code = (*r).value("ok", false) ? kOk : kRefused;
  if (c.as_json || cmd == "dry-run") return print(*r), code;
  std::printf("%s: %s, %zu points, %zu changeovers, about %s\n", file.c_str(),
              (*r).value("ok", false) ? "ok" : "cannot run", (*r)["order"].size(), (*r)["changeovers"].size(),
              fmt_s((*r).value("duration_s", 0.0)).c_str());
  for (const auto& p : (*r)["problems"]) std::printf("  problem: %s\n", p.get<std::string>().c_str());
  return code;
}

int submit(const Ctx& c, const Args& a) {
  json body = {{"operator", a.flags.count("--operator") ? a.flags.at("--operator") : "prompt"},
               {"resume", a.bools.count("--resume") > 0}};
  const std::string& what = a.words[1];
  if (what.find('/') == std::string::npos && !std::ifstream(what))
    body["file"] = what;
  else
    body["sweep"] = read_sweep_file(what);
  auto r = call(c, "POST", "/api/v1/runs", body);
  if (!r) return c.failure;
  if (a.bools.count("--watch")) return watch(c, (*r).value("run", 0LL));
  if (c.as_json) return print(*r);
  std::printf("run %lld started (%lld points)\n", (*r).value("run", 0LL), (*r).value("points", 0LL));
  return kOk;
}

int sweeps(const Ctx& c) {
  auto r = call(c, "GET", "/api/v1/sweeps");
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  for (const auto& sw : (*r)["sweeps"])
    std::printf("%-16s %-20s %3lld points  ~%s\n", sw.value("file", "").c_str(), sw.value("name", "").c_str(),
                sw.value("points", 0LL), fmt_s(sw.value("duration_s", 0.0)).c_str());
  return kOk;
}

std::string str_or(const json& j, const char* k, const char* dflt = "-") {
  return j.contains(k) && j[k].is_string() ? j[k].get<std::string>() : dflt;
}

int list_jobs(const Ctx& c) {
  auto r = call(c, "GET", "/api/v1/jobs");
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  std::printf("%-20s %-32s %-21s %-7s %s\n", "job", "when (time zone)", "next due (UTC)", "enabled", "state");
  for (const auto& j : (*r)["jobs"]) {
    const std::string when =
        str_or(j, "when") + (j.value("when", "") == "now" ? "" : " (" + str_or(j, "time_zone") + ")");
    std::string state = j.value("running", false)  ? "running run " + j["run"].dump()
                        : j["run"].is_number()     ? "interrupted run " + j["run"].dump() + " (resumes)"
                        : j["pending"].is_string() ? std::string(j.value("deferred", false) ? "deferred" : "waiting") +
                                                         " (due " + str_or(j, "pending") + ")"
                                                   : "-";
    std::printf("%-20s %-32s %-21s %-7s %s\n", str_or(j, "name").c_str(), when.c_str(), str_or(j, "next_due").c_str(),
                j.value("enabled", false) ? "yes" : "no", state.c_str());
  }
  for (const auto& p : (*r)["problems"])
    std::fprintf(stderr, "rigctl: rigd could not load %s\n", p.get<std::string>().c_str());
  return kOk;
}

// One history entry as a line: what, when, for which due time and run, and why.
void print_history_entry(const json& e) {
  const json& d = e["detail"];
  std::string what;
  for (const char* k : {"why", "who", "exit_code", "outcome", "url", "error"})
    if (d.contains(k))
      what +=
          std::string(what.empty() ? "" : ", ") + k + " " + (d[k].is_string() ? d[k].get<std::string>() : d[k].dump());
  if (d.contains("reports") && d["reports"].contains("junit"))
    what += (what.empty() ? "" : ", ") + std::string("junit ") + d["reports"]["junit"].get<std::string>();
  std::printf("%6lld  %-20s %-16s %-9s %-21s %-5s %s\n", e.value("id", 0LL), str_or(e, "at").c_str(),
              str_or(e, "job").c_str(), str_or(e, "kind").c_str(), str_or(e, "due").c_str(),
              e["run"].is_number() ? e["run"].dump().c_str() : "-", what.c_str());
}

int job_history(const Ctx& c, const std::string& name) {
  auto r = call(c, "GET", "/api/v1/job-history?limit=100" + (name.empty() ? "" : "&job=" + esc(name)));
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  std::printf("%6s  %-20s %-16s %-9s %-21s %-5s %s\n", "id", "at (UTC)", "job", "kind", "due", "run", "detail");
  for (const auto& e : (*r)["history"]) print_history_entry(e);
  return kOk;
}

// rigctl job ACTION NAME: show, run, enable, disable, history, remove; create FILE.
int job(const Ctx& c, const std::string& action, const std::string& arg) {
  if (action == "history") return job_history(c, arg);
  if (action == "create") {
    std::ifstream f(arg);
    if (!f) return error("cannot read job file '" + arg + "'");
    const json body = json::parse(f, nullptr, false);
    if (body.is_discarded()) return error("job file '" + arg + "' is not JSON");
    auto r = call(c, "POST", "/api/v1/jobs", body);
    if (!r) return c.failure;
    if (c.as_json) return print(*r);
    std::printf("job %s created, next due %s\n", str_or(*r, "name").c_str(), str_or(*r, "next_due").c_str());
    return kOk;
  }
  if (action == "show") {
    auto r = call(c, "GET", "/api/v1/jobs/" + esc(arg));
    if (!r) return c.failure;
    return print(*r);
  }
  const std::string target = "/api/v1/jobs/" + esc(arg) + (action == "remove" ? "" : "/" + action);
  auto r = call(c, action == "remove" ? "DELETE" : "POST", target, action == "remove" ? json(nullptr) : json::object());
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  const char* done = action == "run"      ? "asked to run (it starts when the rig is free, within its window)"
                     : action == "remove" ? "removed"
                     : action == "enable" ? "enabled"
                                          : "disabled";
  std::printf("job %s %s\n", arg.c_str(), done);
  return kOk;
}

std::string num_or(const json& j, const char* k, const char* fmt) {
  if (!j.contains(k) || !j[k].is_number()) return "-";
  char b[48];
  std::snprintf(b, sizeof b, fmt, j[k].get<double>());
  return b;
}

int list_calibrations(const Ctx& c) {
  auto r = call(c, "GET", "/api/v1/calibrations");
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  std::printf("%5s  %-20s %-6s %-8s %-10s %-12s %-12s %s\n", "id", "created (UTC)", "run", "active", "scale",
              "baseline m", "drift ppm", "hash");
  for (const auto& x : (*r)["calibrations"])
    std::printf("%5lld  %-20s %-6s %-8s %-10s %-12s %-12s %.12s\n", x.value("id", 0LL), str_or(x, "created_at").c_str(),
                x["source_run"].is_number() ? x["source_run"].dump().c_str() : "-",
                x.value("active", false) ? "yes" : "", num_or(x, "velocity_scale", "%.4f").c_str(),
                num_or(x, "baseline_m", "%.5f").c_str(), num_or(x, "kit_clock_drift_ppm", "%.1f").c_str(),
                str_or(x, "hash").c_str());
  return kOk;
}

// rigctl calibration ACTION ID: show, activate (--why), compare (--with M, default the active one).
int calibration(const Ctx& c, const Args& a, const std::string& action, const std::string& id) {
  if (action == "show") {
    auto r = call(c, "GET", "/api/v1/calibrations/" + esc(id));
    return r ? print(*r) : c.failure;
  }
  if (action == "activate") {
    json body = json::object();
    if (a.flags.count("--why")) body["why"] = a.flags.at("--why");
    auto r = call(c, "POST", "/api/v1/calibrations/" + esc(id) + "/activate", body);
    if (!r) return c.failure;
    if (c.as_json) return print(*r);
    std::printf("calibration %s active (hash %.12s); later runs apply it\n", id.c_str(), str_or(*r, "hash").c_str());
    return kOk;
  }
  const std::string with = a.flags.count("--with") ? "?with=" + esc(a.flags.at("--with")) : "";
  auto r = call(c, "GET", "/api/v1/calibrations/" + esc(id) + "/compare" + with);
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  std::printf("calibration %s -> %s\n%-40s %14s %14s %12s %10s %7s\n", (*r)["a"].dump().c_str(),
              (*r)["b"].dump().c_str(), "value", "a", "b", "delta", "sigma", "z");
  for (const auto& [name, d] : (*r)["deltas"].items())
    std::printf("%-40s %14.6g %14.6g %12.4g %10s %7s\n", name.c_str(), d.value("a", 0.0), d.value("b", 0.0),
                d.value("delta", 0.0), num_or(d, "sigma", "%.3g").c_str(), num_or(d, "z", "%.1f").c_str());
  return kOk;
}

// rigctl rescore RUN --calibration N|none: the new version, point by point beside the original.
int rescore(const Ctx& c, const Args& a, const std::string& run) {
  if (!a.flags.count("--calibration"))
    throw std::invalid_argument("rescore needs --calibration ID (or none: each point's static lead)");
  const std::string& cal = a.flags.at("--calibration");
  json body = {{"calibration", nullptr}};
  if (cal != "none") {
    std::size_t end = 0;
    long long id = -1;
    try {
      id = std::stoll(cal, &end);
    } catch (const std::exception&) {
    }
    if (id < 1 || end != cal.size())
      throw std::invalid_argument("--calibration: an id >= 1 or none, not '" + cal + "'");
    body["calibration"] = id;
  }
  auto r = call(c, "POST", "/api/v1/runs/" + esc(run) + "/rescore", body);
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  const std::string version = (*r)["version"].dump();
  auto orig = call(c, "GET", "/api/v1/runs/" + esc(run) + "/analyses/1");
  auto now = call(c, "GET", "/api/v1/runs/" + esc(run) + "/analyses/" + version);
  if (!orig || !now) return c.failure;
  std::printf("run %s: analysis version %s with calibration %s (version 1: calibration %s)\n", run.c_str(),
              version.c_str(), cal.c_str(), (*orig)["calibration_id"].dump().c_str());
  std::printf("%6s  %-10s %-11s %12s %12s %9s\n", "point", "surface", "method", "MSE v1", "MSE new", "verdict");
  std::map<int64_t, const json*> before;
  for (const auto& p : (*orig)["points"]) before[p.value("point_id", int64_t{0})] = &p;
  for (const auto& p : (*now)["points"]) {
    const json* b = before.count(p.value("point_id", int64_t{0})) ? before[p.value("point_id", int64_t{0})] : nullptr;
    for (const auto& [m, x] : p["metrics"].items()) {
      const json old = b ? (*b)["metrics"].value(m, json::object()) : json::object();
      std::printf("%6s  %-10s %-11s %12s %12s %9s\n", p["index"].dump().c_str(), str_or(p, "surface").c_str(),
                  m.c_str(), num_or(old, "mse", "%.6f").c_str(), num_or(x, "mse", "%.6f").c_str(),
                  str_or(x, "verdict").c_str());
    }
  }
  for (const auto& sk : (*r)["skipped"])
    std::printf("skipped point %s: %s\n", sk["point"].dump().c_str(), str_or(sk, "reason").c_str());
  return kOk;
}

// rigctl analyses RUN: the run's analysis versions (1: its own; later: rescores).
int analyses(const Ctx& c, const std::string& run) {
  auto r = call(c, "GET", "/api/v1/runs/" + esc(run) + "/analyses");
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  std::printf("%7s  %-12s %-20s %-16s %s\n", "version", "calibration", "created (UTC)", "by", "batrig MSE by surface");
  for (const auto& v : *r) {
    std::string mse;
    for (const auto& [surface, x] : v["summary"].value("batrig", json::object()).items())
      mse += surface + " " + num_or(x, "mse", "%.6f") + "  ";
    std::printf("%7s  %-12s %-20s %-16s %s\n", v["version"].dump().c_str(),
                v["calibration_id"].is_null() ? "none" : v["calibration_id"].dump().c_str(),
                str_or(v, "created_at").c_str(), str_or(v, "created_by").c_str(), mse.c_str());
  }
  return kOk;
}

// rigctl health [history|clear]: the rig's health, its judgements, a technician's clearing.
int health(const Ctx& c, const Args& a, const std::string& action) {
  if (action == "clear") {
    if (!a.flags.count("--why")) throw std::invalid_argument("health clear needs --why TEXT (recorded)");
    auto r = call(c, "POST", "/api/v1/health/clear", {{"why", a.flags.at("--why")}});
    if (!r) return c.failure;
    if (c.as_json) return print(*r);
    std::printf("rig health: good (cleared: %s)\n", str_or(*r, "why").c_str());
    return kOk;
  }
  if (action == "history") {
    auto r = call(c, "GET",
                  "/api/v1/health/history?limit=" + (a.flags.count("--limit") ? esc(a.flags.at("--limit")) : "20"));
    if (!r) return c.failure;
    if (c.as_json) return print(*r);
    std::printf("%-20s %-9s %-12s %-6s %-9s %-11s %s\n", "at (UTC)", "event", "state", "run", "baseline", "level",
                "why");
    for (const auto& h : (*r)["history"])
      std::printf("%-20s %-9s %-12s %-6s %-9s %-11s %s\n", str_or(h, "at").c_str(), str_or(h, "event").c_str(),
                  str_or(h, "state").c_str(), h["run_id"].is_number() ? h["run_id"].dump().c_str() : "-",
                  h["baseline_run"].is_number() ? h["baseline_run"].dump().c_str() : "-",
                  h["detail"].is_object() ? h["detail"].value("level", "-").c_str() : "-", str_or(h, "why").c_str());
    return kOk;
  }
  auto r = call(c, "GET", "/api/v1/health");
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  std::printf("rig health: %s%s%s\n%s\n", str_or(*r, "state").c_str(), (*r)["since"].is_string() ? " since " : "",
              (*r)["since"].is_string() ? (*r)["since"].get<std::string>().c_str() : "", str_or(*r, "why").c_str());
  return str_or(*r, "state") == "good" ? kOk : kMissedLimits;
}

// A POST whose only answer is its status: 0, or why not.
int post(const Ctx& c, const std::string& target, const json& body) {
  auto r = call(c, "POST", target, body);
  if (!r) return c.failure;
  if (c.as_json) return print(*r);
  return kOk;
}

int dispatch(const Ctx& c, const Args& a) {
  const std::string& cmd = a.words[0];
  if (cmd == "calibration" && a.words.size() < 3)
    throw std::invalid_argument("calibration " + a.words.at(1) + " needs a calibration id");
  if (cmd == "job" && a.words.size() < 3 && a.words.at(1) != "history")
    throw std::invalid_argument("job " + a.words.at(1) + " needs " +
                                (a.words[1] == "create" ? "a job file" : "a job name"));
  auto need = [&](const char* what) {
    if (a.words.size() < 2) throw std::invalid_argument(cmd + " needs " + what);
  };
  if (cmd == "ports") return ports(c);
  if (cmd == "status") {
    auto st = call(c, "GET", "/api/v1/status");
    if (!st) return c.failure;
    if (c.as_json) return print(*st);
    print_status(*st);
    return kOk;
  }
  if (cmd == "sweeps") return sweeps(c);
  if (cmd == "validate" || cmd == "dry-run") return need("a sweep file"), validate(c, cmd, a.words[1]);
  if (cmd == "submit") return need("a sweep file (or the name of one in rigd's sweeps directory)"), submit(c, a);
  if (cmd == "watch") return watch(c, 0);
  if (cmd == "pause" || cmd == "resume" || cmd == "abort") return post(c, "/api/v1/sweep/" + cmd, json::object());
  if (cmd == "estop") return post(c, "/api/v1/estop", json::object());
  if (cmd == "confirm") return need("the operator's name"), post(c, "/api/v1/prompt/confirm", {{"who", a.words[1]}});
  if (cmd == "runs") return runs(c, a);
  if (cmd == "run") return need("a run id"), show_run(c, a.words[1]);
  if (cmd == "export") return need("a run id"), export_run(c, a);
  if (cmd == "rescore") return need("a run id"), rescore(c, a, a.words[1]);
  if (cmd == "analyses") return need("a run id"), analyses(c, a.words[1]);
  if (cmd == "jobs") return list_jobs(c);
  if (cmd == "health") return health(c, a, a.words.size() > 1 ? a.words[1] : "");
  if (cmd == "calibrations") return list_calibrations(c);
  if (cmd == "calibration") return calibration(c, a, a.words.at(1), a.words.size() > 2 ? a.words[2] : "");
  if (cmd == "job") return job(c, a.words.at(1), a.words.size() > 2 ? a.words[2] : "");
  return error("unknown command '" + cmd + "' (see rigctl --help)");
}

// The command line on CLI11: global options (also after the command), one subcommand per
// command with its own options and --help. Every option given lands in Args by its name.
class Cli {
 public:
  Cli() {
    app_.fallthrough();  // global options after the command reach the app
    app_.footer(kExitStatus);
    app_.set_version_flag("--version", std::string("rigctl ") + rig::kVersion, "rigctl's version");
    app_.set_help_flag("-h,--help", "this help (COMMAND --help: that command's)");
    valued(&app_, "--url", "URL",
           "rigd's address (default $RIGD_URL, else http://127.0.0.1:8080); https://, IPv6 as http://[::1]:8080; "
           "proxies from http_proxy/https_proxy/no_proxy");
    valued(&app_, "--token-file", "FILE", "the API token, first line (default $RIGD_TOKEN_FILE; keeps it out of ps)");
    valued(&app_, "--token", "TOKEN", "the API token (default $RIGD_TOKEN)");
    valued(&app_, "--cacert", "FILE",
           "https: the CA certificate(s) to trust (default $RIGD_CACERT, else the system's)");
    flag(&app_, "--json", "machine-readable output (watch: one event per line)");
    define_commands();
  }

  /// Parses argv: Args, or an exit code (help and version printed: 0; a usage error named: 2).
  std::variant<Args, int> parse(int argc, char** argv) {
    if (argc < 2) {
      std::cerr << app_.help();
      return kUsage;
    }
    try {
      app_.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
      return app_.exit(e);
    } catch (const CLI::CallForVersion& e) {
      return app_.exit(e);
    } catch (const CLI::ExtrasError&) {
      return unexpected();
    } catch (const CLI::ParseError& e) {
      // No command taken but words left: an unknown command, not "a subcommand is required".
      if (app_.get_subcommands().empty() && !app_.remaining().empty()) return unexpected();
      return error(std::string(e.what()) + " (see " + help_hint() + ")");
    }
    Args a;
    for (CLI::App* sub : app_.get_subcommands()) a.words.push_back(sub->get_name());
    if (!action_.empty()) a.words.push_back(action_);
    if (!positional_.empty()) a.words.push_back(positional_);
    for (const auto& [opt, name] : given_) {
      if (opt->count() == 0) continue;
      if (opt->get_expected_min() == 0)
        a.bools.insert(name);
      else
        a.flags[name] = opt->results().back();
    }
    return a;
  }

 private:
  void valued(CLI::App* on, const std::string& name, const std::string& type, const std::string& what) {
    given_.emplace_back(on->add_option(name, what)->type_name(type), name);
  }
  void flag(CLI::App* on, const std::string& name, const std::string& what) {
    given_.emplace_back(on->add_flag(name, what), name);
  }
  CLI::App* command(const std::string& name, const std::string& what, const std::string& arg = "",
                    const std::string& arg_what = "") {
    CLI::App* s = app_.add_subcommand(name, what);
    s->footer(kExitStatus);
    if (!arg.empty()) s->add_option(arg, positional_, arg_what)->required();
    return s;
  }
  void define_commands() {
    command("status", "rig state, devices and health, the running sweep");
    command("ports", "USB serial ports on this machine (no rigd needed)");
    command("sweeps", "sweep files rigd can run by name");
    command("validate", "plan a sweep file: problems, duration, changeovers", "FILE", "a sweep file");
    command("dry-run", "the whole plan as JSON", "FILE", "a sweep file");
    CLI::App* submit = command("submit", "start a sweep (and follow it)", "FILE|NAME",
                               "a sweep file, or the name of one in rigd's sweeps directory");
    valued(submit, "--operator", "sim|prompt", "simulated bench: who does changeovers (default prompt)");
    given_.back().first->check(CLI::IsMember({"sim", "prompt"}));
    flag(submit, "--resume", "continue the newest unfinished run of this sweep");
    flag(submit, "--watch", "follow it until it ends (exit status as for watch)");
    command("watch", "progress and ETA until the running sweep ends (--json: one event per line)");
    for (const char* c : {"pause", "resume", "abort"}) command(c, std::string(c) + " the running sweep");
    command("estop", "stop everything: motors locked, stand in feed hold, sweep aborted");
    command("confirm", "answer the operator prompt (a changeover is done)", "NAME", "who did it (recorded)");
    CLI::App* runs = command("runs", "stored runs, newest first, a page at a time");
    for (const char* k : {"--sweep", "--surface", "--status", "--outcome", "--bench"}) valued(runs, k, "S", "filter");
    valued(runs, "--from", "DATE", "created on or after (2026-12-01 or 2026-12-01T10:00)");
    valued(runs, "--to", "DATE", "created before");
    valued(runs, "--q", "TEXT", "free text in the sweep, config and provenance");
    valued(runs, "--height", "M", "height in metres (within 5 mm)");
    valued(runs, "--limit", "N", "runs per page (1..500, default 50)");
    valued(runs, "--cursor", "C", "the next page (printed after each page)");
    CLI::Option* cursor = given_.back().first;
    flag(runs, "--all", "follow every page");
    given_.back().first->excludes(cursor);
    command("run", "points and the paper's MSE table", "ID", "a run id");
    CLI::App* ex = command("export", "a run's data, streamed", "ID", "a run id");
    valued(ex, "--format", "csv|json|rslog|junit|html",
           "csv (default), json, rslog, junit (a CI server's report) or html (one page with the plots)");
    given_.back().first->check(CLI::IsMember({"csv", "json", "rslog", "junit", "html"}));
    valued(ex, "-o", "FILE", "write FILE (through FILE.part, renamed when whole) instead of stdout");
    CLI::App* rs = command("rescore", "analyse a stored run again with another calibration (a new analysis version)",
                           "RUN", "a run id");
    valued(rs, "--calibration", "ID|none", "the calibration to apply (none: each point's static lead)");
    command("analyses", "a run's analysis versions: 1 its own, later ones rescored", "RUN", "a run id");
    command("jobs", "the nightly jobs: schedule, next due time, state");
    CLI::App* hl =
        app_.add_subcommand("health", "rig health (exit 1 unless good); history; clear --why (a technician)");
    hl->footer(kExitStatus);
    hl->add_option("ACTION", action_, "history|clear")->check(CLI::IsMember({"history", "clear"}));
    valued(hl, "--why", "TEXT", "clear: the reason (recorded with who)");
    valued(hl, "--limit", "N", "history: rows (default 20)");
    CLI::App* job = app_.add_subcommand("job", "one job: show, run now, enable, disable, history, create, remove");
    job->footer(kExitStatus);
    job->add_option("ACTION", action_, "show|run|enable|disable|history|remove NAME, or create FILE")
        ->required()
        ->check(CLI::IsMember({"show", "run", "enable", "disable", "history", "remove", "create"}));
    job->add_option("NAME", positional_, "the job (history: optional, all jobs without), or a job file for create");
    command("calibrations", "the bench's calibration records, newest first (the active one marked)");
    CLI::App* cal = app_.add_subcommand("calibration", "one calibration record: show, activate (roll back), compare");
    cal->footer(kExitStatus);
    cal->add_option("ACTION", action_, "show|activate|compare ID")
        ->required()
        ->check(CLI::IsMember({"show", "activate", "compare"}));
    cal->add_option("ID", positional_, "the calibration id (its version)");
    valued(cal, "--with", "ID", "compare: the other record (default the active one)");
    valued(cal, "--why", "TEXT", "activate: the reason (recorded)");
    app_.require_subcommand(1);
  }
  // An argument nobody takes: an unknown option or command, named.
  int unexpected() {
    std::vector<std::string> left = app_.remaining();
    for (CLI::App* sub : app_.get_subcommands())
      for (const auto& w : sub->remaining()) left.push_back(w);
    for (const auto& w : left)
      if (w.size() > 1 && w[0] == '-') return error("unknown option '" + w + "' (see " + help_hint() + ")");
    const std::string w = left.empty() ? "?" : left.front();
    return error((app_.get_subcommands().empty() ? "unknown command '" : "unexpected argument '") + w + "' (see " +
                 help_hint() + ")");
  }
  std::string help_hint() {
    const auto subs = app_.get_subcommands();
    return subs.empty() ? "rigctl --help" : "rigctl " + subs.front()->get_name() + " --help";
  }

  CLI::App app_{"rigctl: the command line for rigd's REST API (the routes the web page uses)", "rigctl"};
  std::string positional_, action_;
  std::vector<std::pair<CLI::Option*, std::string>> given_;
};

}  // namespace

int main(int argc, char** argv) {
  Cli cli;
  const auto parsed = cli.parse(argc, argv);
  if (const int* code = std::get_if<int>(&parsed)) return *code;
  const Args& a = std::get<Args>(parsed);
  Ctx c;
  const auto env = [](const char* k) { return std::string(std::getenv(k) ? std::getenv(k) : ""); };
  std::string url = a.flags.count("--url") ? a.flags.at("--url") : env("RIGD_URL");
  if (url.empty()) url = "http://127.0.0.1:8080";
  auto u = http::parse_url(url);
  if (!u) return error("bad --url '" + url + "' (expected http[s]://host:port, IPv6 as http://[::1]:port)");
  c.url = *u;
  c.url.ca_file = a.flags.count("--cacert") ? a.flags.at("--cacert") : env("RIGD_CACERT");
  c.as_json = a.bools.count("--json") > 0;
  try {
    std::string token = a.flags.count("--token") ? a.flags.at("--token") : "";
    const std::string token_file = a.flags.count("--token-file") ? a.flags.at("--token-file") : env("RIGD_TOKEN_FILE");
    if (token.empty() && !token_file.empty()) {
      auto t = rig::read_token_file(token_file);
      if (!t) return error(t.error().message);
      token = t.value();
    }
    if (token.empty()) token = env("RIGD_TOKEN");
    if (!token.empty()) c.auth.push_back("Authorization: Bearer " + token);
    if (const char* user = std::getenv("USER")) c.auth.push_back(std::string("X-Operator: ") + user);
    return dispatch(c, a);
  } catch (const std::exception& e) {
    return error(e.what());
  }
}
