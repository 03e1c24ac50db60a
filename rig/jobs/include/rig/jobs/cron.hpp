#pragma once
// Cron expressions as Vixie cron reads them (crontab(5)), for nightly jobs: five fields, minute
// hour day-of-month month day-of-week, each "*", a number, a range "a-b", a list "a,b-c", a step
// "*/n" or "a-b/n"; month and weekday names ("jan", "mon", any case); 0 and 7 are Sunday; the
// shorthands @yearly (@annually), @monthly, @weekly, @daily (@midnight), @hourly. When day of
// month and day of week are both restricted (neither starts with "*"), a day matches if either
// does, as crontab(5) says.
//
// Times here are civil minutes (wall-clock date and time in the job's time zone); mapping them to
// instants, with the zone's daylight-saving gaps and repeats, is the scheduler's job.
// Pure values: any thread. Errors: parse() names the field and the token that is wrong.

#include <bitset>
#include <optional>
#include <string>
#include <string_view>

#include "rig/core/result.hpp"

namespace rig::jobs {

struct CivilMinute {
  int year = 1970, month = 1, day = 1, hour = 0, minute = 0;  ///< month 1..12, day 1..31
  auto operator<=>(const CivilMinute&) const = default;
};

class Cron {
 public:
  static Result<Cron> parse(std::string_view expr);

  bool matches(const CivilMinute& t) const;
  /// The first matching minute strictly after `t`; nullopt when none comes within 8 years (an
  /// expression such as "0 0 30 2 *" never matches; 8 years cover every leap-day pattern).
  std::optional<CivilMinute> next_after(const CivilMinute& t) const;
  /// The expression as given (trimmed).
  const std::string& text() const { return text_; }
  /// The hour field starts with "*": the job runs by the clock across daylight-saving changes.
  bool hour_wildcard() const { return hour_any_; }

 private:
  bool day_matches(int year, int month, int day) const;
  std::string text_;
  std::bitset<60> minute_;
  std::bitset<24> hour_;
  std::bitset<32> dom_;    // 1..31
  std::bitset<13> month_;  // 1..12
  std::bitset<7> dow_;     // 0 = Sunday
  bool dom_any_ = true, dow_any_ = true, hour_any_ = true;
};

}  // namespace rig::jobs
