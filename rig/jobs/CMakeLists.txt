# rig::jobs: nightly jobs (issue 11, in progress): cron expressions, when they fire in a time zone
# (Howard Hinnant's date/tz over the system's tz database), the planner, job files, webhooks.
rig_add_library(jobs SOURCES src/cron.cpp src/schedule.cpp src/planner.cpp src/job_file.cpp src/webhook.cpp
          src/job_store.cpp src/job_runner.cpp
  DEPS rig::core rig::storage nlohmann_json::nlohmann_json Boost::headers PRIVATE_DEPS rig::log rig::protocols rig::http rig::version date::date-tz)
