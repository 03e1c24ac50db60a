// Rig health (rig/health, docs/health.md): the state, its history of judgements with their
// figures (the page's trend plot), and a technician's clearing. History on a reader thread.
#include "query_params.hpp"
#include "request.hpp"
#include "rig/health/state.hpp"

namespace rig::api {

namespace {

health::HealthService& service(ApiContext& ctx) {
  if (!ctx.health) throw ApiError(409, "this rigd keeps no rig health");
  return *ctx.health;
}

}  // namespace

void add_health_routes(http::Router& r, ApiContext& ctx) {
  r.add("GET", "/api/v1/health", Access::kRead, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      auto& h = service(ctx);
      nlohmann::json st = h.state().to_json();
      st["bench"] = h.bench();
      ex->reply(Response::json(200, st));
    });
  });
  r.add("GET", "/api/v1/health/history", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      only(rq.query, {"limit"});
      const int64_t limit = to_int(rq.query, "limit", 100, 1, 1000);
      on_reader(ctx, ex, [bench = service(ctx).bench(), limit](storage::Db& db) {
        return Response::json(200, {{"bench", bench}, {"history", health::history(db, bench, limit)}});
      });
    });
  });
  r.add("POST", "/api/v1/health/clear", Access::kWrite, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto b = body_object(rq);
      service(ctx).clear(who_of(rq, b), str_field(b, "why", "", true), [ex](Result<nlohmann::json> res) {
        if (!res) return ex->reply(Response::error(status_for(res.error().code), res.error().message));
        ex->reply(Response::json(200, res.value()));
      });
    });
  });
}

}  // namespace rig::api
