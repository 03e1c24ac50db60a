# rig::jobs: nightly jobs (issue 11, in progress): cron expressions so far.
rig_add_library(jobs SOURCES src/cron.cpp DEPS rig::core)
