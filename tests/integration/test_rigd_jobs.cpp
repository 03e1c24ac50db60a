// Nightly jobs through rigd on the simulated bench: a cron job fires when the job clock (moved by
// --debug-hooks, never waited for) reaches its due time, its run's JUnit report is written next to
// the database and validates, and a webhook receiver gets the summary; a technician's lease
// defers a job until it is released; a job run killed with kill -9 is resumed when rigd returns;
// rigctl shows the jobs and their history. Each step synchronises on rigd's "job" events, which
// come after the history row is committed.
#include <signal.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "http_receiver.hpp"
#include "rig/core/time.hpp"
#include "rigd_process.hpp"
#include "shell.hpp"

namespace {

namespace fs = std::filesystem;
using rig::test::Rigd;

struct JobDir {
  std::string db = rig::test::temp_db();
  fs::path dir = fs::path(db).parent_path();
  fs::path jobs = dir / "jobs";
  JobDir() { fs::create_directories(jobs); }
  ~JobDir() { fs::remove_all(dir); }
  void write(const nlohmann::json& job) const {
    std::ofstream(jobs / (job["name"].get<std::string>() + ".json")) << job.dump(2);
  }
  std::vector<std::string> args() const { return {"--db", db, "--jobs", jobs.string(), "--debug-hooks"}; }
};

/// Waits for the job event of `job` with this history kind (replayed from rigd's ring when it came first).
bool job_event(const Rigd& r, const std::string& job, const std::string& kind, nlohmann::json* data = nullptr) {
  return r.wait_event("job", [&](const nlohmann::json& d) {
    if (d.value("job", "") != job || d.value("kind", "") != kind) return false;
    if (data) *data = d;
    return true;
  });
}

std::vector<std::string> history_kinds(const Rigd& r, const std::string& job) {
  const auto h = r.api("GET", "/api/v1/job-history?job=" + job);
  REQUIRE(h.status == 200);
  std::vector<std::string> k;
  for (const auto& e : h.body["history"]) k.insert(k.begin(), e["kind"].get<std::string>());
  return k;
}

}  // namespace

TEST_CASE("a cron job fires on the job clock and its JUnit report and webhook follow the run") {
  rig::test::Receiver hook({200});
  JobDir d;
  d.write({{"name", "nightly"},
           {"sweep", "demo.json"},
           {"when", "0 2 * * *"},
           {"time_zone", "Europe/Zurich"},
           {"tags", {"nightly"}},
           {"notify", {{{"webhook", hook.url()}}}}});
  Rigd r(d.args());
  auto [code, out] = r.rigctl("jobs");
  CHECK(code == 0);
  CHECK_THAT(out, Catch::Contains("nightly") && Catch::Contains("0 2 * * * (Europe/Zurich)"));
  // One second before its next 02:00 in Zurich: the runner's timer, not the test, starts the job.
  const std::string due = r.api("GET", "/api/v1/jobs/nightly").body["next_due"];
  const auto due_t = rig::parse_iso_utc(due);
  REQUIRE(due_t);
  const int utc_hour = std::stoi(due.substr(11, 2));
  CHECK((utc_hour == 1 || utc_hour == 0));  // CET or CEST
  REQUIRE(r.api("POST", "/api/v1/debug/clock", {{"now", rig::iso_utc(*due_t - std::chrono::seconds(1))}}).status ==
          200);
  nlohmann::json started;
  REQUIRE(job_event(r, "nightly", "started", &started));
  CHECK(started["due"] == due);
  const int64_t run = started["run"];
  nlohmann::json report;
  REQUIRE(job_event(r, "nightly", "report", &report));
  const std::string junit = report["detail"]["reports"]["junit"];
  CHECK(fs::path(junit) == d.dir / "reports" / ("run-" + std::to_string(run)) / "junit.xml");
  CHECK(rig::test::sh("xmllint --noout --schema " RIG_SOURCE_DIR "/protocols/junit.xsd " + junit).first == 0);
  // Beside it, the one-page report: a plot per point, polyglot markup an XML parser accepts.
  const std::string html = report["detail"]["reports"]["html"];
  CHECK(fs::path(html) == fs::path(junit).parent_path() / "report.html");
  std::ifstream hf(html);
  const std::string page((std::istreambuf_iterator<char>(hf)), std::istreambuf_iterator<char>());
  std::size_t svgs = 0;
  for (auto i = page.find("<svg"); i != std::string::npos; i = page.find("<svg", i + 1)) ++svgs;
  CHECK(svgs == 4);
  CHECK(rig::test::sh("xmllint --noout " + html).first == 0);
  REQUIRE(hook.wait_for(1, 60));
  const auto body = nlohmann::json::parse(rig::test::Receiver::body(hook.requests()[0]));
  CHECK(body["job"] == "nightly");
  CHECK(body["run"] == run);
  CHECK(body["outcome"] == "pass");
  CHECK(body["exit_code"] == 0);
  CHECK(body["counts"]["done"] == 4);
  CHECK(body["reports"]["junit"] == junit);
  CHECK(body["reports"]["html"] == html);
  CHECK(body["tags"] == nlohmann::json{"nightly"});
  CHECK(body["summary"]["batrig"]["table"]["points"] == 2);
  REQUIRE(job_event(r, "nightly", "notified"));
  CHECK(history_kinds(r, "nightly") == std::vector<std::string>{"started", "finished", "report", "notified"});
  const auto job = r.api("GET", "/api/v1/jobs/nightly");
  CHECK(rig::parse_iso_utc(job.body["next_due"]).value() - *due_t >= std::chrono::hours(23));
  CHECK(job.body["running"] == false);
  auto [hcode, hist] = r.rigctl("job history nightly");
  CHECK(hcode == 0);
  CHECK_THAT(hist, Catch::Contains("notified") && Catch::Contains("junit " + junit));
}

TEST_CASE("a job asked for during a technician's lease starts when the lease is released") {
  JobDir d;
  d.write({{"name", "adhoc"}, {"sweep", "demo.json"}, {"when", "now"}});
  Rigd r(d.args());
  const auto lease = r.api("POST", "/api/v1/lease", {{"who", "ana"}, {"seconds", 120}});
  REQUIRE(lease.status == 201);
  auto [code, out] = r.rigctl("job run adhoc");
  CHECK(code == 0);
  nlohmann::json deferred;
  REQUIRE(job_event(r, "adhoc", "deferred", &deferred));
  CHECK(deferred["detail"]["why"] == "the stand is leased for manual control by ana");
  CHECK(r.api("GET", "/api/v1/jobs/adhoc").body["deferred"] == true);
  REQUIRE(r.api("DELETE", "/api/v1/lease/" + lease.body["lease"].get<std::string>()).status == 200);
  REQUIRE(job_event(r, "adhoc", "started"));
  REQUIRE(r.api("POST", "/api/v1/sweep/abort", nlohmann::json::object()).status == 200);
  nlohmann::json finished;
  REQUIRE(job_event(r, "adhoc", "finished", &finished));
  CHECK(finished["detail"]["exit_code"] == 2);
  CHECK(history_kinds(r, "adhoc").front() == "asked");
  // Unknown and disabled jobs are refused with their reasons.
  CHECK(r.rigctl("job run nope").first == 4);
  CHECK(r.rigctl("job disable adhoc").first == 0);
  auto [dcode, dout] = r.rigctl("job run adhoc");
  CHECK(dcode == 4);
  CHECK_THAT(dout, Catch::Contains("is disabled"));
}

TEST_CASE("a job run killed with kill -9 is resumed when rigd comes back") {
  JobDir d;
  d.write({{"name", "adhoc"}, {"sweep", "demo.json"}, {"when", "now"}});
  int64_t run = 0;
  {
    Rigd r(d.args());
    REQUIRE(r.rigctl("job run adhoc").first == 0);
    nlohmann::json started;
    REQUIRE(job_event(r, "adhoc", "started", &started));
    run = started["run"];
    REQUIRE(r.wait_event("point", [](const nlohmann::json& p) { return p.value("status", "") == "done"; }));
    REQUIRE(::kill(r.pid(), SIGKILL) == 0);
    r.wait();
  }
  Rigd again(d.args());
  nlohmann::json resumed;
  REQUIRE(job_event(again, "adhoc", "resumed", &resumed));
  CHECK(resumed["run"] == run);
  REQUIRE(job_event(again, "adhoc", "report"));
  const auto stored = again.api("GET", "/api/v1/runs/" + std::to_string(run));
  REQUIRE(stored.status == 200);
  CHECK(stored.body["status"] == "finished");
  CHECK(stored.body["points"].size() == 4);
  for (const auto& p : stored.body["points"]) CHECK(p["status"] == "done");
  CHECK(history_kinds(again, "adhoc") == std::vector<std::string>{"asked", "started", "resumed", "finished", "report"});
}

TEST_CASE("jobs over the API: created, listed, refused when bad, removed") {
  JobDir d;
  Rigd r(d.args());
  const auto bad = r.api("POST", "/api/v1/jobs", {{"name", "w"}, {"sweep", "demo.json"}, {"when", "0 25 * * *"}});
  CHECK(bad.status == 400);
  CHECK_THAT(bad.body["error"]["message"].get<std::string>(), Catch::Contains("when"));
  const auto gone = r.api("POST", "/api/v1/jobs", {{"name", "w"}, {"sweep", "nothing.json"}, {"when", "now"}});
  CHECK(gone.status == 400);
  CHECK_THAT(gone.body["error"]["message"].get<std::string>(), Catch::Contains("nothing.json"));
  const auto made =
      r.api("POST", "/api/v1/jobs", {{"name", "weekly"}, {"sweep", "paper.json"}, {"when", "30 3 * * 0"}});
  REQUIRE(made.status == 201);
  CHECK(made.body["source"] == "api");
  CHECK(r.api("POST", "/api/v1/jobs", {{"name", "weekly"}, {"sweep", "paper.json"}, {"when", "now"}}).status == 409);
  CHECK(r.api("GET", "/api/v1/jobs").body["jobs"].size() == 1);
  CHECK(r.api("POST", "/api/v1/jobs/weekly/run", nlohmann::json::object(), false).status == 401);
  CHECK(r.api("GET", "/api/v1/jobs/nope").status == 404);
  CHECK(r.api("GET", "/api/v1/job-history?limit=0").status == 400);
  CHECK(r.api("DELETE", "/api/v1/jobs/weekly").status == 200);
  CHECK(r.api("GET", "/api/v1/jobs").body["jobs"].empty());
}
