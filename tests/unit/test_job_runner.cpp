// The job runner on a job clock the test sets: cron due times start jobs, a missed schedule runs
// once on start-up within its window, a busy rig defers a job until it is free, an interrupted
// job run is resumed after a restart, enable/disable and API-created jobs persist in SQLite, and
// every decision lands in the job history. The rig is a fake (JobHost); SQLite is real.
#include <stdlib.h>

#include <boost/asio/io_context.hpp>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "rig/core/time.hpp"
#include "rig/jobs/job_runner.hpp"

namespace {

using namespace rig;
using namespace std::chrono;
namespace fs = std::filesystem;
using jobs::Instant;

Instant utc(int y, unsigned m, unsigned d, int h, int min = 0, int s = 0) {
  return sys_days{year{y} / month{m} / day{d}} + hours(h) + minutes(min) + std::chrono::seconds(s);
}

struct Rig {
  boost::asio::io_context io;
  fs::path dir;
  std::unique_ptr<storage::Writer> writer;
  Instant now = utc(2026, 12, 18, 12);
  std::optional<std::string> busy;
  std::optional<std::string> refuse;                                   ///< host.start fails with this
  std::vector<std::pair<std::string, std::optional<int64_t>>> starts;  ///< (job, resumed run)
  std::vector<int64_t> reports;
  int64_t next_run = 1;
  std::unique_ptr<jobs::JobRunner> runner;
  std::vector<std::string> problems;

  Rig() {
    char t[] = "/tmp/rig-jobs-XXXXXX";
    REQUIRE(::mkdtemp(t));
    dir = t;
    fs::create_directories(dir / "jobs");
    auto w = storage::Writer::open((dir / "db.sqlite").string());
    REQUIRE(w);
    writer = std::move(w.value());
  }
  ~Rig() {
    runner.reset();
    writer.reset();
    fs::remove_all(dir);
  }
  void job_file(const std::string& name, const nlohmann::json& j) {
    std::ofstream(dir / "jobs" / (name + ".json")) << j.dump(2);
  }
  jobs::JobHost host() {
    jobs::JobHost h;
    h.busy = [this] { return busy; };
    h.start = [this](const jobs::Job& j, std::optional<int64_t> resume, std::function<void(Result<int64_t>)> done) {
      if (refuse) return done(Error{Errc::kInvalidArgument, *refuse});
      starts.emplace_back(j.spec.name, resume);
      done(resume ? *resume : next_run++);
    };
    h.report = [this](int64_t run, std::function<void(nlohmann::json)> done) {
      reports.push_back(run);
      done({{"outcome", "pass"}, {"reports", {{"junit", "run-" + std::to_string(run) + "/junit.xml"}}}});
    };
    return h;
  }
  /// rigd's start-up: load the stored jobs and the files, first plan.
  void start_rigd() {
    writer->flush();  // as rigd's stop drains its writer: the next start reads what was recorded
    runner.reset();
    runner = std::make_unique<jobs::JobRunner>(io, *writer, host(), [this] { return now; });
    auto db = storage::Db::open((dir / "db.sqlite").string(), true);
    REQUIRE(db);
    problems = runner->load(*db.value(), dir / "jobs");
    runner->start();
    settle();
  }
  /// Runs what is ready on the io_context (the timer's wait is not), then lets the writer catch up.
  void settle() {
    io.restart();
    io.poll();
    writer->flush();
  }
  void at(Instant t) {
    now = t;
    runner->poke();
    settle();
  }
  nlohmann::json history(const std::string& job) {
    writer->flush();
    auto db = storage::Db::open((dir / "db.sqlite").string(), true);
    REQUIRE(db);
    auto h = jobs::job_history(*db.value(), job, 100, std::nullopt);
    std::reverse(h.begin(), h.end());  // oldest first
    return h;
  }
  std::vector<std::string> kinds(const std::string& job) {
    std::vector<std::string> k;
    for (const auto& e : history(job)) k.push_back(e["kind"]);
    return k;
  }
  nlohmann::json job(const std::string& name) {
    auto r = runner->get(name);
    REQUIRE(r);
    return r.value();
  }
};

const nlohmann::json kNightly = {
    {"name", "nightly"}, {"sweep", "demo.json"}, {"when", "0 2 * * *"}, {"time_zone", "UTC"}, {"window_h", 6}};

using Starts = std::vector<std::pair<std::string, std::optional<int64_t>>>;

}  // namespace

TEST_CASE("a cron job starts at its due time on the job clock and its run is reported") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  CHECK(rig.starts.empty());
  CHECK(rig.job("nightly")["next_due"] == "2026-12-19T02:00:00Z");
  rig.at(utc(2026, 12, 19, 1, 59, 59));
  CHECK(rig.starts.empty());
  rig.at(utc(2026, 12, 19, 2));
  CHECK(rig.starts == Starts{{"nightly", std::nullopt}});
  CHECK(rig.job("nightly")["running"] == true);
  CHECK(rig.job("nightly")["run"] == 1);
  rig.runner->run_ended(1, 0);
  rig.settle();
  CHECK(rig.reports == std::vector<int64_t>{1});
  CHECK(rig.kinds("nightly") == std::vector<std::string>{"started", "finished", "report"});
  const auto h = rig.history("nightly");
  CHECK(h[0]["due"] == "2026-12-19T02:00:00Z");
  CHECK(h[0]["run"] == 1);
  CHECK(h[1]["detail"]["exit_code"] == 0);
  CHECK(h[2]["detail"]["reports"]["junit"] == "run-1/junit.xml");
  CHECK(rig.job("nightly")["running"] == false);
  CHECK(rig.job("nightly")["next_due"] == "2026-12-20T02:00:00Z");
  rig.at(utc(2026, 12, 19, 7));  // the same due time never starts twice
  CHECK(rig.starts.size() == 1);
}

TEST_CASE("a schedule missed while rigd was down runs once on start-up within its window") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  rig.runner.reset();  // rigd is down from the 18th at noon ...
  rig.now = utc(2026, 12, 21, 3);
  rig.start_rigd();  // ... until the 21st at 03:00: the 02:00 of that day is within its 6 h window
  CHECK(rig.starts == Starts{{"nightly", std::nullopt}});
  CHECK(rig.kinds("nightly") == std::vector<std::string>{"missed", "missed", "started"});
  const auto h = rig.history("nightly");
  CHECK(h[0]["due"] == "2026-12-19T02:00:00Z");
  CHECK(h[1]["due"] == "2026-12-20T02:00:00Z");
  CHECK(h[2]["due"] == "2026-12-21T02:00:00Z");
}

TEST_CASE("a schedule missed beyond its window is recorded as missed and nothing runs") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  rig.runner.reset();
  rig.now = utc(2026, 12, 19, 9);  // 02:00 + 6 h closed at 08:00
  rig.start_rigd();
  CHECK(rig.starts.empty());
  const auto h = rig.history("nightly");
  REQUIRE(h.size() == 1);
  CHECK(h[0]["kind"] == "missed");
  CHECK_THAT(h[0]["detail"]["why"].get<std::string>(), Catch::Contains("window of 21600 s closed"));
}

TEST_CASE("a job deferred by a lease starts when the lease ends within its window") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  rig.busy = "the stand is leased for manual control by ana";
  rig.at(utc(2026, 12, 19, 2));
  rig.at(utc(2026, 12, 19, 3));
  CHECK(rig.starts.empty());
  CHECK(rig.job("nightly")["deferred"] == true);
  rig.busy.reset();
  rig.at(utc(2026, 12, 19, 3, 30));
  CHECK(rig.starts == Starts{{"nightly", std::nullopt}});
  const auto h = rig.history("nightly");
  REQUIRE(h.size() == 2);  // the wait is recorded once
  CHECK(h[0]["kind"] == "deferred");
  CHECK(h[0]["detail"]["why"] == "the stand is leased for manual control by ana");
  CHECK(h[1]["kind"] == "started");
  CHECK(h[1]["due"] == "2026-12-19T02:00:00Z");
  CHECK(h[1]["at"] == "2026-12-19T03:30:00Z");
}

TEST_CASE("a job still deferred when its window closes is missed") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  rig.busy = "a sweep is running (run 4)";
  rig.at(utc(2026, 12, 19, 2));
  rig.at(utc(2026, 12, 19, 8, 0, 1));
  rig.busy.reset();
  rig.at(utc(2026, 12, 19, 8, 30));
  CHECK(rig.starts.empty());
  CHECK(rig.kinds("nightly") == std::vector<std::string>{"deferred", "missed"});
}

TEST_CASE("the higher priority of two waiting jobs goes first and the other follows its run") {
  Rig rig;
  rig.job_file("low", {{"name", "low"}, {"sweep", "demo.json"}, {"when", "0 2 * * *"}, {"priority", 0}});
  rig.job_file("high", {{"name", "high"}, {"sweep", "paper.json"}, {"when", "0 2 * * *"}, {"priority", 5}});
  rig.start_rigd();
  rig.busy = "a sweep is running (run 9)";
  rig.at(utc(2026, 12, 19, 2));
  rig.busy.reset();
  rig.at(utc(2026, 12, 19, 2, 10));
  CHECK(rig.starts == Starts{{"high", std::nullopt}});
  rig.busy = "a sweep is running (run 1)";  // the runner asks the rig; the fake says what rigd would
  rig.at(utc(2026, 12, 19, 2, 20));
  CHECK(rig.starts.size() == 1);
  rig.busy.reset();
  rig.runner->run_ended(1, 0);
  rig.settle();
  CHECK(rig.starts == Starts{{"high", std::nullopt}, {"low", std::nullopt}});
}

TEST_CASE("a job run cut short by a stop is resumed at the next start-up") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  rig.at(utc(2026, 12, 19, 2));
  REQUIRE(rig.starts.size() == 1);
  rig.runner->stop();  // SIGTERM (or kill -9: nothing after this point reaches the runner either)
  rig.runner->run_ended(1, 2);
  rig.settle();
  rig.now = utc(2026, 12, 19, 2, 5);
  rig.start_rigd();
  CHECK(rig.starts == Starts{{"nightly", std::nullopt}, {"nightly", 1}});
  CHECK(rig.kinds("nightly") == std::vector<std::string>{"started", "resumed"});
  rig.runner->run_ended(1, 0);
  rig.settle();
  CHECK(rig.kinds("nightly") == std::vector<std::string>{"started", "resumed", "finished", "report"});
}

TEST_CASE("a job that cannot start is refused with the reason and waits for its next due time") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  rig.refuse = "cannot read sweeps/demo.json: No such file";
  rig.at(utc(2026, 12, 19, 2));
  const auto h = rig.history("nightly");
  REQUIRE(h.size() == 1);
  CHECK(h[0]["kind"] == "refused");
  CHECK(h[0]["detail"]["why"] == "cannot read sweeps/demo.json: No such file");
  CHECK(rig.job("nightly")["running"] == false);
  rig.refuse.reset();
  rig.at(utc(2026, 12, 19, 3));
  CHECK(rig.starts.empty());
  rig.at(utc(2026, 12, 20, 2));
  CHECK(rig.starts.size() == 1);
}

TEST_CASE("a disabled job does not fire and the time it was off is not missed") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  REQUIRE(rig.runner->set_enabled("nightly", false, "ana"));
  rig.start_rigd();  // a person's choice outlives a restart
  CHECK(rig.job("nightly")["enabled"] == false);
  rig.at(utc(2026, 12, 19, 2));
  CHECK(rig.starts.empty());
  const auto asked = rig.runner->run_now("nightly", "ana");
  REQUIRE_FALSE(asked);
  CHECK(asked.error().code == Errc::kRejected);
  REQUIRE(rig.runner->set_enabled("nightly", true, "ana"));
  rig.settle();
  CHECK(rig.starts.empty());
  rig.at(utc(2026, 12, 20, 2));
  CHECK(rig.starts.size() == 1);
  CHECK(rig.kinds("nightly") == std::vector<std::string>{"disabled", "enabled", "started"});
  CHECK(rig.history("nightly")[0]["detail"]["who"] == "ana");
}

TEST_CASE("a job is run when asked and an unknown one is named") {
  Rig rig;
  rig.job_file("adhoc", {{"name", "adhoc"}, {"sweep", "demo.json"}, {"when", "now"}});
  rig.start_rigd();
  CHECK(rig.job("adhoc")["next_due"].is_null());
  REQUIRE(rig.runner->run_now("adhoc", "nightly-ci"));
  rig.settle();
  CHECK(rig.starts == Starts{{"adhoc", std::nullopt}});
  CHECK(rig.kinds("adhoc") == std::vector<std::string>{"asked", "started"});
  const auto again = rig.runner->run_now("adhoc", "x");
  CHECK(again.error().code == Errc::kRejected);
  const auto none = rig.runner->run_now("nope", "x");
  CHECK(none.error().code == Errc::kNotFound);
  CHECK(none.error().message == "no job 'nope'");
}

TEST_CASE("jobs created over the API persist and file jobs are removed only with their file") {
  Rig rig;
  rig.job_file("nightly", kNightly);
  std::ofstream(rig.dir / "jobs" / "broken.json")
      << "{\"name\": \"broken\", \"sweep\": \"x.json\", \"when\": \"61 * * * *\"}";
  rig.start_rigd();
  REQUIRE(rig.problems.size() == 1);
  CHECK_THAT(rig.problems[0], Catch::Contains("broken.json") && Catch::Contains("when"));
  const auto bad =
      rig.runner->add({{"name", "x"}, {"sweep", "demo.json"}, {"when", "0 2 * * *"}, {"colour", 1}}, "ana");
  REQUIRE_FALSE(bad);
  CHECK(bad.error().code == Errc::kInvalidArgument);
  CHECK_THAT(bad.error().message, Catch::Contains("colour"));
  auto made = rig.runner->add({{"name", "weekly"}, {"sweep", "paper.json"}, {"when", "30 3 * * 0"}}, "ana");
  REQUIRE(made);
  CHECK(made.value()["source"] == "api");
  CHECK(rig.runner->add({{"name", "weekly"}, {"sweep", "paper.json"}, {"when", "now"}}, "ana").error().code ==
        Errc::kRejected);
  rig.settle();
  rig.start_rigd();
  CHECK(rig.runner->list().size() == 2);
  CHECK(rig.job("weekly")["next_due"] == "2026-12-20T03:30:00Z");
  const auto file_job = rig.runner->remove("nightly", "ana");
  CHECK(file_job.error().code == Errc::kRejected);
  CHECK_THAT(file_job.error().message, Catch::Contains("nightly.json"));
  REQUIRE(rig.runner->remove("weekly", "ana"));
  rig.settle();
  rig.start_rigd();
  CHECK(rig.runner->list().size() == 1);
  // A job file that stops reading keeps its stored state (a person's disable, an open run) for
  // when it is mended; a file that is gone takes its job with it.
  REQUIRE(rig.runner->set_enabled("nightly", false, "ana"));
  rig.settle();
  std::ofstream(rig.dir / "jobs" / "nightly.json") << "{\"name\": \"nightly\",";
  rig.start_rigd();
  CHECK(rig.runner->list().empty());
  CHECK(rig.kinds("nightly").back() == "disabled");
  rig.job_file("nightly", kNightly);
  rig.start_rigd();
  CHECK(rig.job("nightly")["enabled"] == false);
  fs::remove(rig.dir / "jobs" / "nightly.json");
  rig.start_rigd();
  CHECK(rig.runner->list().empty());
  CHECK(rig.kinds("nightly").back() == "removed");
}

TEST_CASE("a job in a zone with daylight saving fires at its local hour in both seasons") {
  Rig rig;
  rig.job_file("zurich",
               {{"name", "zurich"}, {"sweep", "demo.json"}, {"when", "0 2 * * *"}, {"time_zone", "Europe/Zurich"}});
  rig.start_rigd();
  CHECK(rig.job("zurich")["next_due"] == "2026-12-19T01:00:00Z");  // CET, UTC+1
  rig.runner.reset();
  rig.now = utc(2027, 7, 1, 12);
  rig.start_rigd();  // far outside the window: every winter night's time is missed, none run
  CHECK(rig.starts.empty());
  CHECK(rig.job("zurich")["next_due"] == "2027-07-02T00:00:00Z");  // CEST, UTC+2
}
