#pragma once
// Request plumbing shared by the route files: body and field checks that name the field, the
// mapping of error codes to HTTP statuses, and the two ways a handler runs (guarded on the I/O
// thread, or as a query on a reader thread whose reply is posted back to the I/O thread).
//
// Errors: ApiError (status, message, field) thrown by the checks becomes the API's error body
// {"error": {"status", "message", "field"}}; any other exception a 500.

#include <memory>
#include <optional>
#include <string>

#include <boost/asio/post.hpp>
#include <nlohmann/json.hpp>

#include "rig/api/api.hpp"
#include "rig/api/queries.hpp"

namespace rig::api {

// The names every route file uses (this header is private to rig/api/src).
namespace asio = boost::asio;
using daemon::Daemon;
using daemon::Event;
using daemon::SubmitOptions;
using http::Access;
using http::Exchange;
using http::Request;
using http::Response;

/// kInvalidArgument → 400, kNotFound → 404, kRejected → 409, kTimeout → 504, else 500.
int status_for(Errc e);
/// 200 {"ok": true}, or the error with its status.
http::Response from_status(const Status& s);
/// The body as a JSON object (empty body: {}); 415 for another content type, 400 for bad JSON.
nlohmann::json body_object(const http::Request& rq);
std::string str_field(const nlohmann::json& b, const std::string& k, const std::string& def, bool required = false);
double num_field(const nlohmann::json& b, const std::string& k, std::optional<double> def = std::nullopt);
/// A path parameter that must be an integer ≥ `min` (ids from 1, sequence numbers from 0).
int64_t int_param(const http::Request& rq, const std::string& name, int64_t min);
/// Who asked: the body's "who", else the X-Operator header, else "api" (at most 64 characters).
std::string who_of(const http::Request& rq, const nlohmann::json& b);

/// Runs a handler body, turning ApiError and other exceptions into the API's error replies.
template <class F>
void guarded(const std::shared_ptr<http::Exchange>& ex, F f) {
  try {
    f();
  } catch (const ApiError& e) {
    ex->reply(http::Response::error(e.status, e.what(), e.field));
  } catch (const std::exception& e) {
    ex->reply(http::Response::error(500, std::string("internal error: ") + e.what()));
  }
}

/// A query `f(Db&) -> Response` on a reader thread; the reply goes back through the I/O thread.
/// 503 when the reader queue is full.
template <class F>
void on_reader(ApiContext& ctx, const std::shared_ptr<http::Exchange>& ex, F f) {
  const bool queued = ctx.readers.post([&io = ctx.io, ex, f](storage::Db& db) {
    http::Response r;
    try {
      r = f(db);
    } catch (const ApiError& e) {
      r = http::Response::error(e.status, e.what(), e.field);
    } catch (const std::exception& e) {
      r = http::Response::error(500, std::string("internal error: ") + e.what());
    }
    boost::asio::post(io, [ex, r = std::move(r)]() mutable { ex->reply(std::move(r)); });
  });
  if (!queued) ex->reply(http::Response::error(503, "too many queries queued; retry shortly"));
}

// The route groups, each in its own file; add_api_routes registers them all.
void add_status_routes(http::Router& r, ApiContext& ctx);   // healthz, metrics, status, openapi
void add_event_routes(http::Router& r, ApiContext& ctx);    // the SSE stream and its keep-alives
void add_control_routes(http::Router& r, ApiContext& ctx);  // sweeps, commands, lease, jog
void add_query_routes(http::Router& r, ApiContext& ctx);    // runs, points, exports
void add_job_routes(http::Router& r, ApiContext& ctx);      // nightly jobs and their history
void add_calibration_routes(http::Router& r, ApiContext& ctx);  // calibration records
void add_analysis_routes(http::Router& r, ApiContext& ctx);     // analysis versions, rescoring
void add_health_routes(http::Router& r, ApiContext& ctx);       // rig health

}  // namespace rig::api
