#include "rig/jobs/schedule.hpp"

#include <date/tz.h>

namespace rig::jobs {
namespace {

namespace chr = std::chrono;

Result<const date::time_zone*> zone(const std::string& name) {
  try {
    return date::locate_zone(name);
  } catch (const std::exception&) {
    return Error{Errc::kInvalidArgument,
                 "'" + name + "' is not a time zone in the tz database (e.g. Europe/Zurich, UTC)"};
  }
}

CivilMinute civil(date::local_seconds t) {
  const auto day = chr::floor<date::days>(t);
  const date::year_month_day ymd(day);
  const auto hm = date::hh_mm_ss<chr::seconds>(t - day);
  return {static_cast<int>(ymd.year()), static_cast<int>(static_cast<unsigned>(ymd.month())),
          static_cast<int>(static_cast<unsigned>(ymd.day())), static_cast<int>(hm.hours().count()),
          static_cast<int>(hm.minutes().count())};
}

date::local_seconds local(const CivilMinute& m) {
  return date::local_days(date::year{m.year} / m.month / m.day) + chr::hours(m.hour) + chr::minutes(m.minute);
}

}  // namespace

Status check_time_zone(const std::string& time_zone) {
  auto z = zone(time_zone);
  if (!z) return z.error();
  return ok_status();
}

Result<std::optional<Instant>> next_fire(const Cron& cron, const std::string& time_zone, Instant after) {
  auto z = zone(time_zone);
  if (!z) return z.error();
  const date::time_zone* tz = z.value();
  // Start from the civil minute `after` shows, less an hour: in a repeated hour the civil time
  // runs again, so a candidate may lie before it in civil terms yet after it as an instant.
  CivilMinute m = civil(chr::floor<chr::minutes>(tz->to_local(after) - chr::hours(1)));
  for (;;) {
    const auto next = cron.next_after(m);
    if (!next) return std::optional<Instant>();
    m = *next;
    const date::local_info info = tz->get_info(local(m));
    std::optional<Instant> fire;
    if (info.result == date::local_info::unique) {
      fire = Instant(local(m).time_since_epoch() - info.first.offset);
    } else if (info.result == date::local_info::nonexistent) {
      // Skipped by the clock: a fixed-hour job fires when the jump happens; a by-the-clock job not.
      if (!cron.hour_wildcard()) fire = Instant(info.second.begin);
    } else {  // ambiguous: the repeated hour
      const Instant first(local(m).time_since_epoch() - info.first.offset);
      const Instant second(local(m).time_since_epoch() - info.second.offset);
      fire = first > after || !cron.hour_wildcard() ? first : second;
    }
    if (fire && *fire > after) return fire;
  }
}

}  // namespace rig::jobs
