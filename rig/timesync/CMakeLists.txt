# rig::timesync: device-clock offset and drift from timestamped arrivals (minimum-delay fit).
rig_add_library(timesync SOURCES src/clock_fit.cpp)
