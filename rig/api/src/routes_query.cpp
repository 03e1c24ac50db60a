// Query routes: runs, a run, its audit log and exports, a point's series and raw records. Each
// runs on a reader thread (parameters are checked there too, so a bad one is a 400 from there),
// except exports, which stream from their own thread (export_stream.hpp).
#include "export_stream.hpp"
#include "request.hpp"

namespace rig::api {

void add_query_routes(http::Router& r, ApiContext& ctx) {
  auto query = [&r, &ctx](const std::string& pattern, std::function<Response(storage::Db&, const Request&)> f) {
    r.add("GET", pattern, Access::kRead, [&ctx, f](Request& rq, std::shared_ptr<Exchange> ex) {
      on_reader(ctx, ex, [f, rq](storage::Db& db) { return f(db, rq); });
    });
  };
  query("/api/v1/runs",
        [](storage::Db& db, const Request& rq) { return Response::json(200, list_runs(db, rq.query)); });
  query("/api/v1/runs/{id}",
        [](storage::Db& db, const Request& rq) { return Response::json(200, get_run(db, int_param(rq, "id", 1))); });
  query("/api/v1/runs/{id}/events", [](storage::Db& db, const Request& rq) {
    return Response::json(200, run_events(db, int_param(rq, "id", 1), rq.query));
  });
  // Exports stream (chunked) from their own thread: a run of millions of rows in bounded memory.
  ctx.exports = std::make_unique<ExportStreams>(ctx.io, ctx.readers.path());
  r.add("GET", "/api/v1/runs/{id}/export", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const int64_t id = int_param(rq, "id", 1);
      for (const auto& [k, v] : rq.query)
        if (k != "format") throw ApiError(400, "unknown query parameter '" + k + "' (allowed: format)", k);
      const std::string fmt = rq.q("format").value_or("json");
      const std::string type = export_content_type(fmt);  // 400 for a bad format, before any work
      if (rq.method == "HEAD") {                          // the headers a GET would send; no export runs
        Response head;
        head.content_type = type;
        return ex->reply(std::move(head));
      }
      if (!ctx.exports->start(ex, id, fmt))
        ex->reply(Response::error(
            503, "exports running already: " + std::to_string(ExportStreams::kMaxRunning) + "; retry when one ends"));
    });
  });
  query("/api/v1/points/{id}/series", [](storage::Db& db, const Request& rq) {
    return Response::json(200, point_series(db, int_param(rq, "id", 1), rq.query));
  });
  query("/api/v1/points/{id}/pulses/{seq}", [](storage::Db& db, const Request& rq) {
    return Response::json(200, pulse_record(db, int_param(rq, "id", 1), int_param(rq, "seq", 0)));
  });
}

}  // namespace rig::api
