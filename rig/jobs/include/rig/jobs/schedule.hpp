#pragma once
// When a cron job fires, as an instant: the cron expression is read in the job's time zone (an
// IANA name, "Europe/Zurich", from the system's tz database), and daylight-saving changes are
// handled as cronie does. A job at a fixed hour whose time falls in the hour skipped in spring
// fires once, at the moment the clock jumps; in the hour repeated in autumn it fires once, the
// first time round. A job whose hour field starts with "*" runs by the clock: it skips the times
// that do not exist and fires in both repeated hours.
// Pure functions of their inputs (the clock is the caller's): any thread.
// Errors: an unknown time zone is named.

#include <chrono>
#include <optional>
#include <string>

#include "rig/core/result.hpp"
#include "rig/jobs/cron.hpp"

namespace rig::jobs {

using Instant = std::chrono::sys_seconds;

/// The first instant strictly after `after` at which `cron` fires in `time_zone`; nullopt when
/// it never does (within the next 8 years). Error: the time zone is unknown.
Result<std::optional<Instant>> next_fire(const Cron& cron, const std::string& time_zone, Instant after);

/// Checks a time zone name against the tz database ("'Mars/Olympus' is not a time zone ...").
Status check_time_zone(const std::string& time_zone);

}  // namespace rig::jobs
