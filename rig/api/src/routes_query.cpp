// Query routes: runs, a run, its audit log and exports, a point's series and raw records. Each
// runs on a reader thread (parameters are checked there too, so a bad one is a 400 from there).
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
  query("/api/v1/runs/{id}/export", [](storage::Db& db, const Request& rq) {
    const int64_t id = int_param(rq, "id", 1);
    for (const auto& [k, v] : rq.query)
      if (k != "format") throw ApiError(400, "unknown query parameter '" + k + "' (allowed: format)", k);
    const std::string fmt = rq.q("format").value_or("json");
    Response res;
    res.body = export_run(db, id, fmt, res.content_type);
    res.headers.push_back(
        {"Content-Disposition", "attachment; filename=\"run-" + std::to_string(id) + "." + fmt + "\""});
    return res;
  });
  query("/api/v1/points/{id}/series", [](storage::Db& db, const Request& rq) {
    return Response::json(200, point_series(db, int_param(rq, "id", 1), rq.query));
  });
  query("/api/v1/points/{id}/pulses/{seq}", [](storage::Db& db, const Request& rq) {
    return Response::json(200, pulse_record(db, int_param(rq, "id", 1), int_param(rq, "seq", 0)));
  });
}

}  // namespace rig::api
