# rig::jobs: nightly jobs (issue 11, in progress): cron expressions and when they fire in a time
# zone (Howard Hinnant's date/tz over the system's tz database).
rig_add_library(jobs SOURCES src/cron.cpp src/schedule.cpp src/planner.cpp DEPS rig::core PRIVATE_DEPS date::date-tz)
