// Analysis versions of a run: the run's own (version 1) and every rescore with another calibration
// (rig/rescore). Queries on a reader thread; a rescore through the rescore service.
#include "query_params.hpp"
#include "request.hpp"
#include "rig/rescore/rescore.hpp"
#include "rig/rescore/service.hpp"

namespace rig::api {

namespace {

// "calibration": an id, or null for none (each point's static lead). Required: a rescore that
// silently used today's active calibration would be the wrong kind of default for a comparison.
std::optional<int64_t> calibration_field(const nlohmann::json& b) {
  if (!b.contains("calibration"))
    throw ApiError(400, "field 'calibration' is required: a calibration id, or null for none", "calibration");
  const auto& c = b["calibration"];
  if (c.is_null()) return std::nullopt;
  if (!c.is_number_integer() || c.get<int64_t>() < 1)
    throw ApiError(400, "field 'calibration' must be a calibration id (an integer >= 1) or null", "calibration");
  return c.get<int64_t>();
}

template <class F>
Response or_404(F f) {
  try {
    return Response::json(200, f());
  } catch (const std::out_of_range& e) {
    throw ApiError(404, e.what());
  }
}

}  // namespace

void add_analysis_routes(http::Router& r, ApiContext& ctx) {
  r.add("GET", "/api/v1/runs/{id}/analyses", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    on_reader(ctx, ex, [rq](storage::Db& db) {
      return or_404([&] { return rescore::list_analyses(db, int_param(rq, "id", 1)); });
    });
  });
  r.add(
      "GET", "/api/v1/runs/{id}/analyses/{version}", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
        on_reader(ctx, ex, [rq](storage::Db& db) {
          return or_404([&] { return rescore::get_analysis(db, int_param(rq, "id", 1), int_param(rq, "version", 1)); });
        });
      });
  r.add("POST", "/api/v1/runs/{id}/rescore", Access::kWrite, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      if (!ctx.rescore) throw ApiError(409, "this rigd does not rescore runs");
      const auto b = body_object(rq);
      for (const auto& [k, v] : b.items())
        if (k != "calibration" && k != "who") throw ApiError(400, "unknown field '" + k + "'", k);
      ctx.rescore->rescore(
          int_param(rq, "id", 1), calibration_field(b), who_of(rq, b), [ex](Result<nlohmann::json> res) {
            if (res) return ex->reply(Response::json(201, res.value()));
            const Errc c = res.error().code;
            ex->reply(Response::error(c == Errc::kTransient ? 503 : status_for(c), res.error().message));
          });
    });
  });
}

}  // namespace rig::api
