#pragma once
// The REST API (/api/v1, JSON; protocols/openapi.json documents it and a test holds the two
// together), /healthz, Prometheus /metrics and the Server-Sent Events stream, as routes on an
// http::Router. Commands go to the Daemon on the I/O thread; queries run on the ReaderPool and
// reply from the I/O thread. Threading: routes are added and run on the I/O thread.
//
// Error bodies: {"error": {"status", "message", "field"?}}. 400 bad input (names the field), 401/403
// auth, 404 unknown resource, 409 not now (busy, nothing to confirm, no lease), 413 body too large,
// 415 not JSON, 503 query queue full (or two exports running).

#include <filesystem>
#include <memory>
#include <set>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "rig/calibration/service.hpp"
#include "rig/daemon/daemon.hpp"
#include "rig/health/service.hpp"
#include "rig/http/router.hpp"
#include "rig/http/server.hpp"
#include "rig/jobs/job_runner.hpp"
#include "rig/rescore/service.hpp"
#include "rig/storage/reader_pool.hpp"

namespace rig::api {

class ExportStreams;
class StatusPush;

struct ApiContext {
  ApiContext(boost::asio::io_context& i, daemon::Daemon& d, storage::ReaderPool& r);
  ~ApiContext();  // cancels running exports and joins their threads (after the io_context stopped)
  boost::asio::io_context& io;
  daemon::Daemon& daemon;
  storage::ReaderPool& readers;
  http::Server* server = nullptr;    ///< for its request metrics and event-stream tickets
  std::filesystem::path sweeps_dir;  ///< submissions by file name resolve here only
  std::filesystem::path openapi;     ///< protocols/openapi.json
  std::set<std::shared_ptr<http::Stream>> streams;
  std::unique_ptr<boost::asio::steady_timer> heartbeat;
  std::unique_ptr<ExportStreams> exports;   ///< made by add_api_routes
  std::unique_ptr<StatusPush> status_push;  ///< the streams' status events (routes_events.cpp)
  /// rigd --debug-hooks: POST /api/v1/debug/stall blocks the I/O thread (tests of a busy host).
  bool debug_hooks = false;
  /// The nightly jobs (null when rigd serves no API beyond a --run); set_job_clock moves their
  /// clock (POST /api/v1/debug/clock under --debug-hooks).
  jobs::JobRunner* jobs = nullptr;
  /// Calibration records (GET/compare/activate); null in tests that build routes without one.
  calibration::CalibrationService* calibration = nullptr;
  /// Rescoring runs with another calibration; null in tests that build routes without one.
  rescore::RescoreService* rescore = nullptr;
  /// Rig health (GET /api/v1/health, clear); null in tests that build routes without one.
  health::HealthService* health = nullptr;
  std::function<void(jobs::Instant)> set_job_clock;
};

void add_api_routes(http::Router& router, ApiContext& ctx);

}  // namespace rig::api
