// Cron expressions as crontab(5) defines them: fields, names, steps, the day-of-month/day-of-week
// OR rule, shorthands, leap days, and errors that name the field and token; and when a job fires in
// a time zone across daylight-saving changes (cronie's rules), from the system's tz database.
#include <catch2/catch.hpp>

#include "rig/jobs/cron.hpp"
#include "rig/jobs/schedule.hpp"

using rig::jobs::CivilMinute;
using rig::jobs::Cron;

namespace {

Cron cron(const char* e) {
  auto c = Cron::parse(e);
  INFO(e << ": " << (c ? "" : c.error().message));
  REQUIRE(c);
  return c.value();
}

std::string next(const char* e, CivilMinute t) {
  const auto n = cron(e).next_after(t);
  if (!n) return "never";
  char b[32];
  std::snprintf(b, sizeof b, "%04d-%02d-%02d %02d:%02d", n->year, n->month, n->day, n->hour, n->minute);
  return b;
}

}  // namespace

TEST_CASE("cron: the next minute of common schedules") {
  const CivilMinute fri_late{2026, 12, 18, 23, 59};  // a Friday
  CHECK(next("0 2 * * *", fri_late) == "2026-12-19 02:00");
  CHECK(next("@daily", fri_late) == "2026-12-19 00:00");
  CHECK(next("*/15 9-17 * * mon-fri", fri_late) == "2026-12-21 09:00");          // over the weekend
  CHECK(next("*/15 9-17 * * 1-5", {2026, 12, 21, 9, 0}) == "2026-12-21 09:15");  // strictly after
  CHECK(next("30 3 * * 0", fri_late) == "2026-12-20 03:30");
  CHECK(next("30 3 * * 7", fri_late) == "2026-12-20 03:30");  // 7 is Sunday too
  CHECK(next("@weekly", fri_late) == "2026-12-20 00:00");
  CHECK(next("@monthly", fri_late) == "2027-01-01 00:00");
  CHECK(next("@yearly", fri_late) == "2027-01-01 00:00");
  CHECK(next("@hourly", {2026, 12, 18, 10, 0}) == "2026-12-18 11:00");
  CHECK(next("5/20 * * * *", {2026, 12, 18, 10, 30}) == "2026-12-18 10:45");  // 5, 25, 45
  CHECK(next("0 0 * JAN,Jul *", fri_late) == "2027-01-01 00:00");
}

TEST_CASE("cron: day of month and day of week both restricted match either") {
  // crontab(5): "30 4 1,15 * 5" runs at 4:30 on the 1st and 15th of each month and every Friday.
  const Cron c = cron("30 4 1,15 * 5");
  CHECK(c.matches({2027, 1, 1, 4, 30}));   // a Friday and the 1st
  CHECK(c.matches({2027, 1, 8, 4, 30}));   // a Friday
  CHECK(c.matches({2027, 1, 15, 4, 30}));  // the 15th, a Friday as well
  CHECK(c.matches({2027, 2, 1, 4, 30}));   // the 1st, a Monday
  CHECK_FALSE(c.matches({2027, 2, 2, 4, 30}));
  // A field that starts with '*' (here "*/2": days 1, 3, 5, ...) is not "restricted" in
  // crontab(5)'s sense: then both fields must match.
  const Cron star = cron("0 0 */2 * 1");
  CHECK(star.matches({2027, 2, 1, 0, 0}));        // the 1st (odd: 1, 3, 5, ...) and a Monday
  CHECK_FALSE(star.matches({2027, 2, 8, 0, 0}));  // a Monday on the 8th (even)
}

TEST_CASE("cron: leap days come every four years and impossible dates never") {
  CHECK(next("0 12 29 2 *", {2026, 12, 18, 0, 0}) == "2028-02-29 12:00");
  CHECK(next("0 0 30 2 *", {2026, 12, 18, 0, 0}) == "never");
  CHECK(next("0 0 31 * *", {2027, 4, 1, 0, 0}) == "2027-05-31 00:00");  // April has 30 days
}

TEST_CASE("cron: bad expressions name the field and the token") {
  struct Bad {
    const char* expr;
    const char* says;
  };
  for (const Bad& b :
       {Bad{"61 * * * *", "minute field: '61' is out of range 0-59"},
        Bad{"* 24 * * *", "hour field: '24' is out of range 0-23"},
        Bad{"* * 0 * *", "day of month field: '0' is out of range 1-31"},
        Bad{"* * * 13 *", "month field: '13' is out of range 1-12"},
        Bad{"* * * * 8", "day of week field: '8' is out of range 0-7"},
        Bad{"* * * foo *", "month field: 'foo' is not a number or a name"},
        Bad{"*/0 * * * *", "minute field: '*/0' has a step"},
        Bad{"10-5 * * * *", "minute field: '10-5' is a range that runs backwards"},
        Bad{"1,,2 * * * *", "minute field: '1,,2' has an empty list item"}, Bad{"* * * *", "has 4 fields, needs 5"},
        Bad{"@fortnightly", "unknown shorthand '@fortnightly'"}}) {
    const auto c = Cron::parse(b.expr);
    INFO(b.expr);
    REQUIRE_FALSE(c);
    CHECK_THAT(c.error().message, Catch::Contains(b.says));
  }
}

namespace {

using rig::jobs::Instant;

Instant utc(int y, unsigned mo, unsigned d, int h, int mi) {
  return Instant(std::chrono::sys_days(std::chrono::year{y} / mo / d) + std::chrono::hours(h) +
                 std::chrono::minutes(mi));
}

std::string fire(const char* e, const char* zone, Instant after) {
  auto f = rig::jobs::next_fire(cron(e), zone, after);
  INFO(e << " in " << zone << ": " << (f ? "" : f.error().message));
  REQUIRE(f);
  if (!*f) return "never";
  const auto day = std::chrono::floor<std::chrono::days>(**f);
  const std::chrono::year_month_day ymd(day);
  const auto min = std::chrono::duration_cast<std::chrono::minutes>(**f - day).count();
  char b[64];
  std::snprintf(b, sizeof b, "%04d-%02u-%02u %02lld:%02lldZ", static_cast<int>(ymd.year()),
                static_cast<unsigned>(ymd.month()), static_cast<unsigned>(ymd.day()), static_cast<long long>(min / 60),
                static_cast<long long>(min % 60));
  return b;
}

}  // namespace

TEST_CASE("schedule: a cron job fires at its local time in its zone") {
  CHECK(fire("0 2 * * *", "UTC", utc(2026, 12, 18, 3, 0)) == "2026-12-19 02:00Z");
  CHECK(fire("0 2 * * *", "Europe/Zurich", utc(2026, 12, 18, 3, 0)) == "2026-12-19 01:00Z");   // CET = UTC+1
  CHECK(fire("0 2 * * *", "America/New_York", utc(2027, 7, 1, 0, 0)) == "2027-07-01 06:00Z");  // EDT = UTC-4
  CHECK(fire("0 0 30 2 *", "UTC", utc(2026, 12, 18, 0, 0)) == "never");
}

TEST_CASE("schedule: spring forward fires a fixed-hour job at the jump and skips by-the-clock times") {
  // Zurich, 2027-03-28: at 01:00Z the clock jumps from 02:00 CET to 03:00 CEST.
  CHECK(fire("30 2 * * *", "Europe/Zurich", utc(2027, 3, 27, 12, 0)) == "2027-03-28 01:00Z");
  CHECK(fire("30 2 * * *", "Europe/Zurich", utc(2027, 3, 28, 1, 0)) == "2027-03-29 00:30Z");   // once
  CHECK(fire("30 * * * *", "Europe/Zurich", utc(2027, 3, 28, 0, 30)) == "2027-03-28 01:30Z");  // 03:30 CEST
}

TEST_CASE("schedule: fall back fires a fixed-hour job once and a by-the-clock job in both hours") {
  // Zurich, 2027-10-31: at 01:00Z the clock goes back from 03:00 CEST to 02:00 CET.
  CHECK(fire("30 2 * * *", "Europe/Zurich", utc(2027, 10, 30, 12, 0)) == "2027-10-31 00:30Z");  // 02:30 CEST
  CHECK(fire("30 2 * * *", "Europe/Zurich", utc(2027, 10, 31, 0, 30)) == "2027-11-01 01:30Z");  // not again
  CHECK(fire("0 * * * *", "Europe/Zurich", utc(2027, 10, 31, 0, 0)) == "2027-10-31 01:00Z");    // 02:00 CET
  CHECK(fire("0 * * * *", "Europe/Zurich", utc(2027, 10, 31, 1, 0)) == "2027-10-31 02:00Z");    // 03:00 CET
}

TEST_CASE("schedule: an unknown time zone is named") {
  const auto f = rig::jobs::next_fire(cron("0 2 * * *"), "Mars/Olympus", utc(2026, 12, 18, 0, 0));
  REQUIRE_FALSE(f);
  CHECK_THAT(f.error().message, Catch::Contains("'Mars/Olympus' is not a time zone"));
  CHECK(rig::jobs::check_time_zone("Europe/Zurich"));
}
