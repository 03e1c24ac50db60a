// The nightly-job planner on an injected clock: due times, deferral while the rig is busy, the
// window, downtime (the latest due time runs once, older ones are missed), priorities, new and
// disabled jobs. Days of schedule in microseconds; no waiting for wall time.
#include <catch2/catch.hpp>

#include "rig/jobs/job_file.hpp"
#include "rig/jobs/planner.hpp"

using namespace rig::jobs;
using std::chrono::hours;
using std::chrono::minutes;
using std::chrono::seconds;

namespace {

Instant at(int d, int h, int m = 0) {  // 2026-12-d h:m UTC
  return Instant(std::chrono::sys_days(std::chrono::year{2026} / 12 / static_cast<unsigned>(d)) + hours(h) +
                 minutes(m));
}

JobSpec job(const char* name, const char* cron, int priority = 0, seconds window = hours(6)) {
  JobSpec j;
  j.name = name;
  auto c = Cron::parse(cron);
  REQUIRE(c);
  j.when = c.value();
  j.priority = priority;
  j.window = window;
  return j;
}

std::string show(const std::vector<Action>& as) {
  std::string o;
  for (const auto& a : as) {
    const char* k = a.kind == Action::kStart ? "start" : a.kind == Action::kDefer ? "defer" : "missed";
    const auto h = std::chrono::floor<hours>(a.due - std::chrono::floor<std::chrono::days>(a.due)).count();
    const auto day = std::chrono::year_month_day(std::chrono::floor<std::chrono::days>(a.due)).day();
    o += std::string(o.empty() ? "" : ", ") + k + " " + a.job + " " + std::to_string(static_cast<unsigned>(day)) + "d" +
         std::to_string(h) + "h";
  }
  return o;
}

}  // namespace

TEST_CASE("planner: a job starts at its due time and not before or twice") {
  const std::vector<JobSpec> jobs = {job("nightly", "0 2 * * *")};
  std::map<std::string, JobState> st;
  CHECK(show(plan(jobs, st, at(18, 0), true)).empty());  // first seen: its schedule starts now
  REQUIRE(next_wake(jobs, st));
  CHECK(*next_wake(jobs, st) == at(18, 2));
  CHECK(show(plan(jobs, st, at(18, 1, 59), true)).empty());
  CHECK(show(plan(jobs, st, at(18, 2), true)) == "start nightly 18d2h");
  CHECK(show(plan(jobs, st, at(18, 2, 1), true)).empty());
  CHECK(*next_wake(jobs, st) == at(19, 2));
}

TEST_CASE("planner: a busy rig defers a job once and it starts when the rig is free within its window") {
  const std::vector<JobSpec> jobs = {job("nightly", "0 2 * * *")};
  std::map<std::string, JobState> st;
  plan(jobs, st, at(18, 0), true);
  const auto deferred = plan(jobs, st, at(18, 2), false, "a technician holds the lease");
  CHECK(show(deferred) == "defer nightly 18d2h");
  CHECK(deferred[0].why == "a technician holds the lease");
  CHECK(show(plan(jobs, st, at(18, 3), false)).empty());  // recorded once
  CHECK(show(plan(jobs, st, at(18, 4), true)) == "start nightly 18d2h");
}

TEST_CASE("planner: a deferral that outlives its window is missed") {
  const std::vector<JobSpec> jobs = {job("nightly", "0 2 * * *", 0, hours(1))};
  std::map<std::string, JobState> st;
  plan(jobs, st, at(18, 0), true);
  CHECK(show(plan(jobs, st, at(18, 2), false)) == "defer nightly 18d2h");
  REQUIRE(next_wake(jobs, st));
  const Instant wake = *next_wake(jobs, st);
  CHECK(wake == at(18, 3) + seconds(1));
  const auto missed = plan(jobs, st, wake, false);
  CHECK(show(missed) == "missed nightly 18d2h");
  CHECK_THAT(missed[0].why, Catch::Contains("window of 3600 s closed"));
  CHECK(show(plan(jobs, st, at(18, 5), true)).empty());
}

TEST_CASE("planner: after downtime the latest due time runs once and older ones are missed") {
  const std::vector<JobSpec> jobs = {job("nightly", "0 2 * * *")};
  std::map<std::string, JobState> st;
  st["nightly"].seen_until = at(15, 3);  // rigd was down from the 15th
  CHECK(show(plan(jobs, st, at(18, 2, 30), true)) == "missed nightly 16d2h, missed nightly 17d2h, start nightly 18d2h");
  std::map<std::string, JobState> late;
  late["nightly"].seen_until = at(15, 3);
  CHECK(show(plan(jobs, late, at(18, 9), true)) ==
        "missed nightly 16d2h, missed nightly 17d2h, missed nightly 18d2h");  // 7 h late: outside 6 h
}

TEST_CASE("planner: the higher priority goes first and the other waits its turn") {
  const std::vector<JobSpec> jobs = {job("calibration", "0 2 * * *", 0), job("regression", "0 2 * * *", 5)};
  std::map<std::string, JobState> st;
  plan(jobs, st, at(18, 0), true);
  CHECK(show(plan(jobs, st, at(18, 2), true)) == "defer calibration 18d2h, start regression 18d2h");
  CHECK(show(plan(jobs, st, at(18, 3), false)).empty());  // regression runs
  CHECK(show(plan(jobs, st, at(18, 4), true)) == "start calibration 18d2h");
}

TEST_CASE("planner: a disabled job does nothing") {
  std::vector<JobSpec> jobs = {job("nightly", "0 2 * * *")};
  jobs[0].enabled = false;
  std::map<std::string, JobState> st;
  CHECK(show(plan(jobs, st, at(18, 0), true)).empty());
  CHECK(show(plan(jobs, st, at(19, 3), true)).empty());
  CHECK_FALSE(next_wake(jobs, st));
}

TEST_CASE("job files: the fixture loads and bad fields are named") {
  const Job j = load_job(RIG_SOURCE_DIR "/fixtures/jobs/nightly-demo.json");
  CHECK(j.spec.name == "nightly-demo");
  CHECK(j.sweep == "demo.json");
  REQUIRE(j.spec.when);
  CHECK(j.spec.when->text() == "0 2 * * *");
  CHECK(j.spec.time_zone == "Europe/Zurich");
  CHECK(j.spec.window == hours(6));
  CHECK(j.tags == std::vector<std::string>{"nightly", "demo"});
  CHECK_FALSE(j.baseline_run);
  CHECK(job_from_json(j.to_json(), "round trip").to_json() == j.to_json());

  const nlohmann::json good = {{"name", "n"}, {"sweep", "demo.json"}, {"when", "now"}};
  CHECK_FALSE(job_from_json(good, "x").spec.when);  // runs when asked only
  CHECK_FALSE(job_from_json(good, "x").judged());
  nlohmann::json first = good;
  first["baseline"] = {{"first", true}};
  CHECK(job_from_json(first, "x").baseline_first);
  CHECK(job_from_json(first, "x").judged());
  CHECK(job_from_json(job_from_json(first, "x").to_json(), "x").baseline_first);
  struct Bad {
    nlohmann::json patch;
    const char* says;
  };
  for (const Bad& b :
       {Bad{{{"when", "0 25 * * *"}}, "field 'when' is not \"now\" or a cron expression: cron hour"},
        Bad{{{"time_zone", "Mars/Olympus"}}, "field 'time_zone' 'Mars/Olympus' is not a time zone"},
        Bad{{{"colour", "red"}}, "field 'colour' is not a known field"},
        Bad{{{"name", "a b"}}, "field 'name' must be 1 to 64 letters"},
        Bad{{{"sweep", "../x.json"}}, "field 'sweep' must name a file in the bench's sweeps/"},
        Bad{{{"notify", {{{"webhook", "ftp://x"}}}}}, "field 'notify[0].webhook' must be an http(s) URL"},
        Bad{{{"window_h", 500}}, "field 'window_h' = 500"}, Bad{{{"baseline", {{"run", 0}}}}, "field 'baseline.run'"},
        Bad{{{"baseline", {{"run", 3}, {"first", true}}}},
            "field 'baseline' must be {\"run\": ID} or {\"first\": true}"},
        Bad{{{"baseline", {{"first", false}}}}, "\"first\" can only be true"}}) {
    nlohmann::json j2 = good;
    j2.update(b.patch);
    INFO(j2.dump());
    try {
      job_from_json(j2, "jobs/n.json");
      FAIL("accepted");
    } catch (const std::runtime_error& e) {
      CHECK_THAT(e.what(), Catch::Contains("jobs/n.json: ") && Catch::Contains(b.says));
    }
  }
}
