// rigd's REST API over real HTTP against the simulated rig: bad input, auth, traversal and
// oversize requests are refused with the API's error body; the manual lease checks soft limits;
// a sweep submitted over the API prompts the operator, records the confirmation, streams its
// events, and its results come back through the query, series, raw-record and export routes.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "rig/http/client.hpp"
#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"
#include "rig/version.hpp"
#include "rigd_process.hpp"
#include "shell.hpp"

namespace {

using nlohmann::json;
using rig::test::ApiReply;
using rig::test::Rigd;
using rig::test::temp_db;
const std::string kSrc = RIG_SOURCE_DIR;

// Sends raw bytes and returns the status line's code (for requests the client would not build).
int raw_status(int port, const std::string& bytes) {
  // A request line the client library can't produce: write it through a socket by hand.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  REQUIRE(::write(fd, bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size()));
  std::string reply;
  char buf[4096];
  ssize_t n;
  while ((n = ::read(fd, buf, sizeof buf)) > 0) {
    reply.append(buf, static_cast<std::size_t>(n));
    if (reply.find("\r\n\r\n") != std::string::npos) break;
  }
  ::close(fd);
  return reply.size() > 12 ? std::stoi(reply.substr(9, 3)) : 0;
}

}  // namespace

namespace {
// Checks /metrics against the Prometheus text format 0.0.4: HELP and TYPE before a family's
// samples, every sample "name{labels} value" with a number for the value, and counters exact
// integers (process_cpu_seconds_total, a float counter, aside). Returns sample name → value text.
std::map<std::string, std::string> parse_prometheus(const std::string& text) {
  std::map<std::string, std::string> samples, types;
  std::istringstream in(text);
  std::string line;
  auto metric_name = [](const std::string& s) {
    std::size_t i = 0;
    while (i < s.size() && (std::isalnum(static_cast<unsigned char>(s[i])) || s[i] == '_' || s[i] == ':')) ++i;
    return s.substr(0, i);
  };
  while (std::getline(in, line)) {
    INFO(line);
    REQUIRE_FALSE(line.empty());
    if (line.rfind("# HELP ", 0) == 0) continue;
    if (line.rfind("# TYPE ", 0) == 0) {
      std::istringstream t(line.substr(7));
      std::string name, type;
      t >> name >> type;
      CHECK((type == "counter" || type == "gauge" || type == "histogram"));
      CHECK(types.emplace(name, type).second);  // one TYPE per family
      continue;
    }
    const std::string name = metric_name(line);
    REQUIRE_FALSE(name.empty());
    std::size_t i = name.size();
    if (i < line.size() && line[i] == '{') i = line.find('}', i) + 1;
    REQUIRE(i < line.size());
    REQUIRE(line[i] == ' ');
    const std::string value = line.substr(i + 1);
    std::string family = name;
    for (const char* suffix : {"_bucket", "_sum", "_count"})
      if (!types.count(family) && family.size() > std::strlen(suffix) &&
          family.compare(family.size() - std::strlen(suffix), std::string::npos, suffix) == 0)
        family = family.substr(0, family.size() - std::strlen(suffix));
    REQUIRE(types.count(family));  // declared before its samples
    char* end = nullptr;
    std::strtod(value.c_str(), &end);
    CHECK((*end == '\0' || value == "+Inf"));
    if (types[family] == "counter" && family != "process_cpu_seconds_total")
      CHECK(value.find_first_not_of("0123456789") == std::string::npos);
    samples[line.substr(0, i)] = value;
  }
  return samples;
}
}  // namespace

TEST_CASE("API: /metrics is valid Prometheus text with integer counters, process series and build info") {
  Rigd d({"--serve", "--db", temp_db()});
  auto m = d.api("GET", "/metrics", nullptr, false);
  REQUIRE(m.status == 200);
  const auto s = parse_prometheus(m.raw);
  CHECK(s.at("rigd_pulses_total") == "0");
  CHECK(s.at("rigd_log_dropped_total") == "0");
  CHECK(std::stod(s.at("process_resident_memory_bytes")) > 1e6);
  CHECK(std::stod(s.at("process_open_fds")) >= 3);
  CHECK(std::stod(s.at("process_start_time_seconds")) > 1.6e9);  // a Unix time, not ticks since boot
  CHECK(s.at("rig_build_info{version=\"" + std::string(rig::kVersion) + "\"}") == "1");
}

TEST_CASE("API: over the Crazyradio the status carries the link's quality and /metrics its rigd_radio series") {
  Rigd d({"--serve", "--db", temp_db(), "--bench", std::string(RIG_SOURCE_DIR) + "/fixtures/bench-sim-radio.json"});
  REQUIRE(d.wait_event("state", [](const nlohmann::json& e) { return e.value("event", "") == "devices_up"; }));
  const auto st = d.api("GET", "/api/v1/status");
  REQUIRE(st.status == 200);
  const auto& link = st.body["devices"]["crazyflie"]["link"];
  CHECK(link["uri"] == "radio://0/80/2M/E7E7E7E7E7");
  CHECK(link["safelink"] == true);
  CHECK(link["acked"].get<uint64_t>() > 0);
  CHECK(link["ack_rate"].get<double>() > 0.9);
  const auto s = parse_prometheus(d.api("GET", "/metrics", nullptr, false).raw);
  CHECK(std::stoull(s.at("rigd_radio_acks_total")) > 0);
  CHECK(std::stoull(s.at("rigd_radio_transfers_total")) >= std::stoull(s.at("rigd_radio_acks_total")));
  CHECK(s.at("rigd_radio_safelink") == "1");
  CHECK(std::stod(s.at("rigd_radio_ack_ratio")) > 0.9);
  // Over UDP there is no radio: no such series.
  Rigd u({"--serve", "--db", temp_db()});
  CHECK(parse_prometheus(u.api("GET", "/metrics", nullptr, false).raw).count("rigd_radio_acks_total") == 0);
}

TEST_CASE("API: with reads protected, /healthz and /metrics stay open to scrapers unless protect_monitoring") {
  auto bench = json::parse(std::ifstream(kSrc + "/fixtures/bench-sim.json"));
  bench["sim_config"] = kSrc + "/fixtures/sim.json";
  bench["api"]["protect_reads"] = true;
  char dir[] = "/tmp/rig-api-access-XXXXXX";
  REQUIRE(::mkdtemp(dir));
  const std::string path = std::string(dir) + "/bench.json";
  std::ofstream(path) << bench.dump();
  {
    Rigd d({"--bench", path, "--serve", "--db", temp_db()});
    CHECK(d.api("GET", "/api/v1/status", nullptr, false).status == 401);
    CHECK(d.api("GET", "/healthz", nullptr, false).status != 401);
    CHECK(d.api("GET", "/metrics", nullptr, false).status == 200);
  }
  bench["api"]["protect_monitoring"] = true;
  std::ofstream(path) << bench.dump();
  Rigd d({"--bench", path, "--serve", "--db", temp_db()});
  CHECK(d.api("GET", "/metrics", nullptr, false).status == 401);
  CHECK(d.api("GET", "/healthz", nullptr, false).status == 401);
  CHECK(d.api("GET", "/metrics").status == 200);
}

TEST_CASE("API: bad input, auth failures, traversal and oversize requests get clear errors") {
  Rigd d({"--serve", "--db", temp_db()});
  SECTION("reads are open, health and metrics are served") {
    auto st = d.api("GET", "/api/v1/status", nullptr, false);
    CHECK(st.status == 200);
    CHECK(st.body["bench"] == "sim");
    auto m = d.api("GET", "/metrics", nullptr, false);
    CHECK(m.status == 200);
    CHECK_THAT(m.raw, Catch::Contains("rigd_device_health{device=\"stand\"}") &&
                          Catch::Contains("rigd_http_request_seconds_bucket"));
  }
  SECTION("writes need the token") {
    auto r = d.api("POST", "/api/v1/sweep/pause", json::object(), false);
    CHECK(r.status == 401);
    CHECK(r.headers["www-authenticate"].find("Bearer") == 0);
    rig::http::Url u;
    u.port = static_cast<uint16_t>(d.port());
    auto wrong = rig::http::request(u, "POST", "/api/v1/estop", "{}", {"Authorization: Bearer not-the-token-at-all"});
    REQUIRE(wrong);
    CHECK(wrong->status == 403);
  }
  SECTION("malformed bodies and parameters name the problem") {
    rig::http::Url u;
    u.port = static_cast<uint16_t>(d.port());
    const std::vector<std::string> auth = {"Authorization: Bearer " + rig::test::kSimToken};
    auto bad = rig::http::request(u, "POST", "/api/v1/runs", "{not json", auth);
    REQUIRE(bad);
    CHECK(bad->status == 400);
    CHECK_THAT(bad->body, Catch::Contains("not valid JSON"));
    CHECK(raw_status(d.port(), "POST /api/v1/runs HTTP/1.1\r\nHost: x\r\n" + auth[0] +
                                   "\r\nContent-Type: text/plain\r\nContent-Length: 2\r\n\r\n{}") == 415);
    auto unknown = d.api("POST", "/api/v1/runs", {{"file", "demo.json"}, {"colour", "red"}});
    CHECK(unknown.status == 400);
    CHECK(unknown.body["error"]["field"] == "colour");
    auto inline_bad = d.api("POST", "/api/v1/runs",
                            {{"sweep", {{"name", "x"}, {"axes", {{"surface", {"table"}}, {"height_m", "high"}}}}}});
    CHECK(inline_bad.status == 400);
    CHECK(inline_bad.body["error"]["field"] == "sweep");
    CHECK_THAT(inline_bad.body["error"]["message"].get<std::string>(), Catch::Contains("height_m"));
    auto q = d.api("GET", "/api/v1/runs?limit=0");
    CHECK(q.status == 400);
    CHECK(q.body["error"]["field"] == "limit");
    CHECK(d.api("GET", "/api/v1/runs?from=yesterday").body["error"]["field"] == "from");
    CHECK(d.api("GET", "/api/v1/runs?colour=red").body["error"]["field"] == "colour");
    CHECK(d.api("GET", "/api/v1/runs/abc").status == 400);
    CHECK(d.api("GET", "/api/v1/runs/999").status == 404);
    CHECK(d.api("GET", "/api/v1/points/1/series?max_points=5").status == 400);
    CHECK(d.api("DELETE", "/api/v1/status").status == 405);
    CHECK(d.api("GET", "/api/v1/nothing").status == 404);
    CHECK(raw_status(d.port(), "BROKEN\r\n\r\n") == 400);
  }
  SECTION("sweep files resolve inside the sweeps directory only; the static server stays inside web/") {
    for (const char* f : {"../bench-sim.json", "/etc/passwd", ".hidden.json"}) {
      INFO(f);
      CHECK(d.api("POST", "/api/v1/sweeps/validate", {{"file", f}}).status == 400);
    }
    CHECK(d.api("POST", "/api/v1/sweeps/validate", {{"file", "missing.json"}}).status == 404);
    for (const char* p : {"/../fixtures/bench-sim.json", "/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2fetc%2fpasswd",
                          "/vendor/uplot/../../package.json", "/.gitignore", "/%00index.html"}) {
      INFO(p);
      const int code = raw_status(d.port(), std::string("GET ") + p + " HTTP/1.1\r\nHost: x\r\n\r\n");
      CHECK((code == 404 || code == 400));
    }
    CHECK(raw_status(d.port(), "GET / HTTP/1.1\r\nHost: x\r\n\r\n") == 200);
  }
  SECTION("oversize bodies are refused with 413") {
    rig::http::Url u;
    u.port = static_cast<uint16_t>(d.port());
    auto r = rig::http::request(u, "POST", "/api/v1/sweeps/validate", std::string(2 << 20, ' '),
                                {"Authorization: Bearer " + rig::test::kSimToken});
    REQUIRE(r);
    CHECK(r->status == 413);
  }
  SECTION("validation and dry run: a sweep beyond the soft limits is reported, nothing moves") {
    json sw;
    std::ifstream(kSrc + "/fixtures/sweeps/demo.json") >> sw;
    auto ok = d.api("POST", "/api/v1/sweeps/validate", {{"sweep", sw}});
    CHECK(ok.status == 200);
    CHECK(ok.body["ok"] == true);
    CHECK(ok.body["order"].size() == 4);
    CHECK(ok.body["duration_s"].get<double>() > 0);
    sw["profile"]["x_to_mm"] = -900;  // past x_min_mm = -790
    auto bad = d.api("POST", "/api/v1/sweeps/validate", {{"sweep", sw}});
    CHECK(bad.body["ok"] == false);
    REQUIRE(!bad.body["problems"].empty());
    auto submit = d.api("POST", "/api/v1/runs", {{"sweep", sw}});
    CHECK(submit.status == 400);
  }
  SECTION("manual control under a lease: soft limits, thrust limit, one lease at a time") {
    CHECK(d.api("POST", "/api/v1/jog", {{"lease", "nope"}, {"x_mm", -300}}).status == 409);
    // The stand is homed at bring-up; wait for it (a status round trip per iteration).
    auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < until && d.api("GET", "/api/v1/status").body["devices_up"] != true) {
    }
    auto lease = d.api("POST", "/api/v1/lease", {{"who", "tech"}, {"seconds", 30}});
    REQUIRE(lease.status == 201);
    const std::string l = lease.body["lease"];
    CHECK(d.api("POST", "/api/v1/lease", {{"who", "other"}}).status == 409);
    auto far = d.api("POST", "/api/v1/jog", {{"lease", l}, {"x_mm", -2000}});
    CHECK(far.status == 400);
    CHECK_THAT(far.body["error"]["message"].get<std::string>(), Catch::Contains("soft limits"));
    CHECK(d.api("POST", "/api/v1/jog", {{"lease", l}, {"x_mm", -100}, {"feed_mm_min", 6000}}).status == 200);
    // The reported position follows Grbl's status reports; wait for the report of the end point.
    until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    auto x = [&] { return d.api("GET", "/api/v1/status").body["devices"]["stand"]["x_mm"].get<double>(); };
    while (std::chrono::steady_clock::now() < until && std::abs(x() + 100) > 0.5) {
    }
    CHECK(std::abs(x() + 100) <= 0.5);
    CHECK(d.api("POST", "/api/v1/motor-test", {{"lease", l}, {"thrust", 0.95}}).status == 400);
    CHECK(d.api("POST", "/api/v1/motor-test", {{"lease", l}, {"thrust", 0.3}, {"seconds", 1}}).status == 200);
    CHECK(d.api("POST", "/api/v1/runs", {{"file", "demo.json"}}).status == 409);  // leased
    CHECK(d.api("DELETE", "/api/v1/lease/" + l).status == 200);
    CHECK(d.api("DELETE", "/api/v1/lease/" + l).status == 409);
  }
}

TEST_CASE("API: a jog ended by a feed hold (the e-stop) answers 409 with the reason") {
  Rigd d({"--serve", "--db", temp_db()});
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until && d.api("GET", "/api/v1/status").body["devices_up"] != true) {
  }
  auto lease = d.api("POST", "/api/v1/lease", {{"who", "tech"}, {"seconds", 60}});
  REQUIRE(lease.status == 201);
  const std::string l = lease.body["lease"];
  ApiReply jog;  // a slow jog: its reply comes when the motion ends
  std::thread t([&] { jog = d.api("POST", "/api/v1/jog", {{"lease", l}, {"x_mm", -700}, {"feed_mm_min", 600}}); });
  until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until &&
         d.api("GET", "/api/v1/status").body["devices"]["stand"]["state"] != "Run") {
  }
  CHECK(d.api("POST", "/api/v1/estop", nlohmann::json::object()).status == 200);
  t.join();
  CHECK(jog.status == 409);
  CHECK_THAT(jog.body["error"]["message"].get<std::string>(), Catch::Contains("feed hold"));
}

TEST_CASE("API: a sweep submitted over HTTP prompts the operator, streams events and serves its results") {
  const std::string db = temp_db();
  Rigd d({"--serve", "--db", db});
  auto sub = d.api("POST", "/api/v1/runs", {{"file", "demo.json"}, {"operator", "prompt"}, {"who", "nightly"}});
  REQUIRE(sub.status == 201);
  const int64_t run = sub.body["run"];
  CHECK(d.api("POST", "/api/v1/runs", {{"file", "demo.json"}}).status == 409);  // one sweep at a time

  // Follow the event stream: answer every prompt, collect point results, stop at the end.
  rig::http::Url u;
  u.port = static_cast<uint16_t>(d.port());
  int prompts = 0, points = 0, exit_code = -1;
  std::set<std::string> kinds;
  auto r = rig::http::stream_events(
      u, "/api/v1/events", {},
      [&](const std::string& ev, const std::string& data) {
        kinds.insert(ev);
        const auto j = json::parse(data);
        if (ev == "prompt") {
          ++prompts;
          CHECK(d.api("GET", "/api/v1/status").body["state"] == "waiting_for_operator");
          CHECK(d.api("POST", "/api/v1/prompt/confirm", json::object()).status == 400);  // who is required
          CHECK(d.api("POST", "/api/v1/prompt/confirm", {{"who", "alice"}}).status == 200);
        }
        if (ev == "point" && j["data"]["status"] == "done") ++points;
        if (ev == "state" && j["data"].value("event", "") == "finished") {
          exit_code = j["data"]["exit_code"];
          return false;
        }
        return true;
      },
      120);
  REQUIRE(r);
  CHECK(prompts >= 1);
  CHECK(points == 4);
  CHECK(exit_code == 0);
  CHECK(kinds.count("progress"));

  // Queries.
  auto runs = d.api("GET", "/api/v1/runs?surface=carpet&status=finished");
  REQUIRE(runs.status == 200);
  REQUIRE(runs.body["runs"].size() == 1);
  CHECK(runs.body["runs"][0]["id"] == run);
  CHECK(d.api("GET", "/api/v1/runs?surface=tile").body["runs"].empty());
  CHECK(d.api("GET", "/api/v1/runs?q=demo").body["runs"].size() == 1);
  CHECK(d.api("GET", "/api/v1/runs?q=%25").body["runs"].empty());  // LIKE wildcards are literal
  auto one = d.api("GET", "/api/v1/runs/" + std::to_string(run));
  REQUIRE(one.status == 200);
  CHECK(one.body["points"].size() == 4);
  const auto& table = one.body["summary"];
  // The paper's pattern: ultrasonic (batrig) beats optical flow on the table.
  CHECK(table["batrig"]["table"]["mse"].get<double>() < table["flow"]["table"]["mse"].get<double>());
  const int64_t pid = one.body["points"][0]["id"];
  auto series = d.api("GET", "/api/v1/points/" + std::to_string(pid) + "/series?max_points=200");
  REQUIRE(series.status == 200);
  for (const char* s : {"truth", "paper", "batrig", "flow", "onboard"}) {
    INFO(s);
    CHECK(series.body["series"][s]["t"].size() > 10);
    CHECK(series.body["series"][s]["t"].size() <= 200);
    CHECK(series.body["series"][s]["v"].size() == series.body["series"][s]["t"].size());
  }
  CHECK(series.body["phases"]["diff"].size() > 10);
  auto pulse = d.api("GET", "/api/v1/points/" + std::to_string(pid) + "/pulses/0");
  REQUIRE(pulse.status == 200);
  CHECK(pulse.body["i"].size() > 10);
  CHECK(pulse.body["magnitude"].size() == pulse.body["i"].size());
  CHECK(d.api("GET", "/api/v1/points/" + std::to_string(pid) + "/pulses/999999").status == 404);

  // Exports.
  auto csv = d.api("GET", "/api/v1/runs/" + std::to_string(run) + "/export?format=csv");
  CHECK(csv.status == 200);
  CHECK(csv.raw.rfind("run,point,surface", 0) == 0);
  CHECK(std::count(csv.raw.begin(), csv.raw.end(), '\n') > 100);
  CHECK(std::count(csv.raw.begin(), csv.raw.end(), '\n') == std::count(csv.raw.begin(), csv.raw.end(), '\r'));  // CRLF
  auto js = d.api("GET", "/api/v1/runs/" + std::to_string(run) + "/export?format=json");
  CHECK(js.body["points"][0]["estimates"].size() > 10);
  CHECK(d.api("GET", "/api/v1/runs/" + std::to_string(run) + "/export?format=xls").status == 400);
  const std::string log = std::filesystem::path(db).parent_path() / "run.rslog";
  auto [code, out] = d.rigctl("export " + std::to_string(run) + " --format rslog -o " + log);
  CHECK(code == 0);
  auto [ecode, eout] = [&] {
    std::string o;
    FILE* f = ::popen((std::string(RIG_BIN_DIR) + "/rig-estimate " + log + " 2>&1").c_str(), "r");
    char b[512];
    while (std::fgets(b, sizeof b, f)) o += b;
    return std::pair{WEXITSTATUS(::pclose(f)), o};
  }();
  INFO(eout);
  CHECK(ecode == 0);  // the exported raw log is a Red Swallow log the offline tools read
  CHECK_THAT(eout, Catch::Contains("pairs"));

  // rigctl over the same API.
  auto [rc, rout] = d.rigctl("runs --surface carpet");
  CHECK(rc == 0);
  CHECK_THAT(rout, Catch::Contains("demo"));
  auto [rc2, rout2] = d.rigctl("run " + std::to_string(run));
  CHECK(rc2 == 0);
  CHECK_THAT(rout2, Catch::Contains("MSE (m/s)^2 per method and surface"));

  // The confirmation is in the audit log with the operator's name.
  auto ev = d.api("GET", "/api/v1/runs/" + std::to_string(run) + "/events");
  bool alice = false;
  for (const auto& e : ev.body["events"]) alice = alice || (e["kind"] == "operator" && e["who"] == "alice");
  CHECK(alice);
}

TEST_CASE("rigctl submit --watch: exit 0 when the sweep passes, 1 when it misses its limits, 2 on error") {
  Rigd d({"--serve", "--db", temp_db()});
  // One table point at the stand's fixed height: no changeover, a few seconds.
  json sw;
  std::ifstream(kSrc + "/fixtures/sweeps/demo.json") >> sw;
  sw["name"] = "watch-pass";
  sw["axes"]["surface"] = {"table"};
  sw["axes"]["height_m"] = {0.56};
  const std::string dir = std::filesystem::path(temp_db()).parent_path();
  std::ofstream(dir + "/pass.json") << sw.dump();
  sw["name"] = "watch-fail";
  sw["limits"]["batrig"]["mse"] = {{"pass", 1e-9}, {"marginal", 2e-9}};  // no real point meets this
  std::ofstream(dir + "/fail.json") << sw.dump();

  auto [pass, pass_out] = d.rigctl("submit " + dir + "/pass.json --operator sim --watch");
  INFO(pass_out);
  CHECK(pass == 0);
  CHECK_THAT(pass_out, Catch::Contains("point 1/1") && Catch::Contains("finished, exit code 0"));
  // The final table has figures, not NaN (its cells are {mse, points}).
  CHECK_THAT(pass_out, Catch::Contains("  batrig") && !Catch::Contains("nan"));
  auto [fail, fail_out] = d.rigctl("submit " + dir + "/fail.json --operator sim --watch");
  INFO(fail_out);
  CHECK(fail == 1);
  CHECK_THAT(fail_out, Catch::Contains("fail"));
  auto [bad, bad_out] = d.rigctl("submit " + dir + "/missing.json");
  CHECK(bad == 2);
  auto [valid, valid_out] = d.rigctl("validate " + dir + "/pass.json");
  CHECK(valid == 0);
  CHECK_THAT(valid_out, Catch::Contains("ok, 1 points"));
}

namespace {
using rig::test::sh;
}  // namespace

TEST_CASE("rigctl behaves like a Unix tool: help, version, unknown flags, paging, token file, exit codes 0 to 5") {
  const std::string bin = RIG_BIN_DIR "/rigctl";
  auto [help, help_out] = sh(bin + " --help");
  CHECK(help == 0);
  CHECK_THAT(help_out, Catch::Contains("exit status: 0 ok") && Catch::Contains("--token-file"));
  auto [rhelp, rhelp_out] = sh(bin + " runs --help");
  CHECK(rhelp == 0);
  CHECK_THAT(rhelp_out, Catch::Contains("Usage: rigctl runs [OPTIONS]") && Catch::Contains("--cursor C") &&
                            Catch::Contains("--all") && Catch::Contains("exit status: 0 ok"));
  auto [ver, ver_out] = sh(bin + " --version");
  CHECK(ver == 0);
  CHECK(ver_out == "rigctl " + std::string(rig::kVersion) + "\n");
  auto [unknown, unknown_out] = sh(bin + " status --frobnicate");
  CHECK(unknown == 2);
  CHECK_THAT(unknown_out, Catch::Contains("unknown option '--frobnicate' (see rigctl status --help)"));
  auto [unknown_cmd, unknown_cmd_out] = sh(bin + " frobnicate");
  CHECK(unknown_cmd == 2);
  CHECK_THAT(unknown_cmd_out, Catch::Contains("unknown command 'frobnicate'"));
  auto [excl, excl_out] = sh(bin + " runs --all --cursor 3");
  CHECK(excl == 2);
  CHECK_THAT(excl_out, Catch::Contains("--cursor excludes --all"));
  CHECK(sh(bin + " --url http://127.0.0.1:1 status").first == 3);  // unreachable

  Rigd d({"--serve", "--db", temp_db()});
  json sw;
  std::ifstream(kSrc + "/fixtures/sweeps/demo.json") >> sw;
  sw["name"] = "tool";
  sw["axes"]["surface"] = {"table"};
  sw["axes"]["height_m"] = {0.56};
  const std::string dir = std::filesystem::path(temp_db()).parent_path();
  const std::string file = dir + "/tool.json";
  std::ofstream(file) << sw.dump();
  auto [idle_watch, idle_watch_out] = d.rigctl("watch");  // nothing ran yet: returns, does not hang
  CHECK(idle_watch == 4);
  CHECK_THAT(idle_watch_out, Catch::Contains("nothing to watch"));
  CHECK(d.rigctl("submit " + file + " --operator sim --watch").first == 0);  // run 1
  CHECK(d.rigctl("submit " + file + " --operator sim").first == 0);          // run 2
  auto [busy, busy_out] = d.rigctl("submit " + file + " --operator sim");    // while run 2 runs
  CHECK(busy == 4);
  CHECK_THAT(busy_out, Catch::Contains("HTTP 409"));
  auto [w, w_out] = d.rigctl("watch --json");  // NDJSON until run 2 ends
  CHECK(w == 0);
  std::istringstream lines(w_out);
  std::string line, last;
  int events = 0;
  while (std::getline(lines, line)) {
    const auto j = json::parse(line, nullptr, false);
    REQUIRE_FALSE(j.is_discarded());
    ++events;
    last = j["event"];
  }
  CHECK(events >= 2);
  CHECK(last == "state");
  // Run 3 (the 4-point demo, so the abort lands mid-run), aborted while a watcher follows it:
  // the watcher exits 5.
  std::pair<int, std::string> aborted;
  std::thread watcher([&] { aborted = d.rigctl("submit demo.json --operator sim --watch"); });
  REQUIRE(d.wait_event("progress", [](const json& e) { return e.value("run", 0) == 3; }));
  CHECK(d.api("POST", "/api/v1/sweep/abort", json::object()).status == 200);
  watcher.join();
  INFO(aborted.second);
  CHECK(aborted.first == 5);
  // Paging: one run a page, newest first, through all three.
  std::vector<int64_t> ids;
  std::string cursor;
  for (int page = 0; page < 3; ++page) {
    auto [rc, out] = d.rigctl("runs --limit 1 --json" + (cursor.empty() ? "" : " --cursor " + cursor));
    REQUIRE(rc == 0);
    const auto j = json::parse(out);
    REQUIRE(j["runs"].size() == 1);
    ids.push_back(j["runs"][0]["id"].get<int64_t>());
    cursor = j["next_cursor"].is_null() ? "" : j["next_cursor"].get<std::string>();
  }
  CHECK(ids == std::vector<int64_t>{3, 2, 1});
  CHECK(cursor.empty());
  auto [all, all_out] = d.rigctl("runs --limit 1 --all --json");
  CHECK(all == 0);
  CHECK(json::parse(all_out)["runs"].size() == 3);
  // The token from a file (not on the command line, where ps shows it).
  std::ofstream(dir + "/good-token") << "sim-bench-token-not-secret\n";
  std::ofstream(dir + "/bad-token") << "not-the-token\n";
  const std::string url = " --url " + d.url();
  auto [bad, bad_out] = sh(bin + url + " --token-file " + dir + "/bad-token pause");
  CHECK(bad == 4);
  CHECK_THAT(bad_out, Catch::Contains("HTTP 403"));
  auto [good, good_out] = sh("RIGD_TOKEN_FILE=" + dir + "/good-token " + bin + url + " pause");
  CHECK_THAT(good_out, !Catch::Contains("HTTP 403") && !Catch::Contains("HTTP 401"));
  CHECK(sh(bin + url + " --token-file " + dir + "/missing pause").first == 2);
}

// One scoring rule, one table: the MSE a point event reports is the stored metrics row, the
// table rigd prints and announces at the end is the API's run summary, and both are the mean
// of the stored rows per method and surface.
TEST_CASE("one run: the printed table, the stored metrics, the point events and the API summary agree") {
  const std::string db = temp_db();
  Rigd d({"--run", kSrc + "/fixtures/sweeps/demo.json", "--serve", "--db", db});
  rig::http::Url u;
  u.port = static_cast<uint16_t>(d.port());
  std::map<int, json> point_mse;  // point index → the "point" event's mse per method
  json table;
  int64_t run = 0;
  auto r = rig::http::stream_events(
      u, "/api/v1/events?after=0", {},
      [&](const std::string& ev, const std::string& data) {
        const auto j = json::parse(data)["data"];
        if (ev == "point" && j["status"] == "done") point_mse[j["point"].get<int>()] = j["mse"];
        if (ev == "state" && j.value("event", "") == "finished") {
          table = j["table"];
          run = j["run"];
          return false;
        }
        return true;
      },
      120);
  REQUIRE(run > 0);
  REQUIRE(point_mse.size() == 4);
  REQUIRE(d.read_until("results in"));

  // The stored rows: each point's metrics.mse is what its event said.
  auto conn = rig::storage::Db::open(db, true);
  REQUIRE(conn);
  std::map<std::string, std::map<std::string, std::pair<double, int>>> mean;
  rig::storage::Statement q(**conn,
                            "SELECT p.idx, json_extract(p.params_json, '$.surface'), m.method, m.mse FROM metrics m "
                            "JOIN points p ON p.id = m.point_id WHERE p.run_id = ? AND p.status = 'done'");
  q.bind(1, run);
  int rows = 0;
  while (q.step()) {
    ++rows;
    const int idx = static_cast<int>(q.integer(0));
    const std::string surface = q.text(1), method = q.text(2);
    INFO("point " << idx << " " << method);
    CHECK(point_mse[idx][method].get<double>() == q.num(3));
    mean[method][surface].first += q.num(3);
    ++mean[method][surface].second;
  }
  CHECK(rows == 20);

  // The API's summary is the announced table, and the mean of the stored rows.
  const auto got = d.api("GET", "/api/v1/runs/" + std::to_string(run));
  REQUIRE(got.status == 200);
  CHECK(got.body["summary"] == table);
  for (const auto& [method, by] : mean) {
    for (const auto& [surface, acc] : by) {
      INFO(method << " on " << surface);
      CHECK(table[method][surface]["mse"].get<double>() == Approx(acc.first / acc.second).epsilon(1e-12));
      CHECK(table[method][surface]["points"] == acc.second);
    }
  }
  // The printed table: one row per method, one column per surface (sorted), 4 decimals.
  for (const char* method : {"paper", "batrig", "flow", "onboard"}) {
    char row[128];
    std::snprintf(row, sizeof row, "  %-12s %12.4f %12.4f", method, table[method]["carpet"]["mse"].get<double>(),
                  table[method]["table"]["mse"].get<double>());
    CHECK_THAT(d.text(), Catch::Contains(row));
  }
}
