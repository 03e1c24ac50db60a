# rig::api: the REST API's routes, the event stream, /metrics and the SQL queries behind them, on
# rig::http's Beast-free router.
rig_add_library(api
  SOURCES src/api.cpp src/request.cpp src/routes_status.cpp src/routes_events.cpp src/status_push.cpp src/routes_control.cpp
          src/routes_query.cpp src/metrics.cpp src/queries.cpp src/point_queries.cpp src/export.cpp
          src/query_params.cpp src/export_stream.cpp src/junit.cpp
          src/reports.cpp src/html_report.cpp src/routes_jobs.cpp src/routes_calibration.cpp src/routes_analyses.cpp src/routes_health.cpp
  DEPS rig::daemon rig::http rig::storage rig::jobs rig::calibration rig::rescore rig::health PRIVATE_DEPS rig::log PkgConfig::SQLITE3)
