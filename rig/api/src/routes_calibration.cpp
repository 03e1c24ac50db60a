// Calibration routes: the bench's calibration records (rig/calibration), a comparison of two, and
// activation (roll back = activate an older one). Queries on a reader thread; activation through
// the calibration service on the I/O thread.
#include "query_params.hpp"
#include "request.hpp"
#include "rig/calibration/record.hpp"
#include "rig/calibration/store.hpp"

namespace rig::api {

namespace {

calibration::CalibrationService& service(ApiContext& ctx) {
  if (!ctx.calibration) throw ApiError(409, "this rigd keeps no calibration records");
  return *ctx.calibration;
}

nlohmann::json record_or_404(storage::Db& db, int64_t id) {
  try {
    return calibration::get_record(db, id);
  } catch (const std::out_of_range& e) {
    throw ApiError(404, e.what());
  }
}

}  // namespace

void add_calibration_routes(http::Router& r, ApiContext& ctx) {
  r.add("GET", "/api/v1/calibrations", Access::kRead, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const std::string bench = service(ctx).bench();
      on_reader(ctx, ex,
                [bench](storage::Db& db) { return Response::json(200, calibration::list_records(db, bench)); });
    });
  });
  r.add("GET", "/api/v1/calibrations/{id}", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    on_reader(ctx, ex,
              [rq](storage::Db& db) { return Response::json(200, record_or_404(db, int_param(rq, "id", 1))); });
  });
  // ?with=M compares record ID (a) with M (b); without it, with the active record.
  r.add("GET", "/api/v1/calibrations/{id}/compare", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      std::optional<int64_t> active;
      if (service(ctx).active()) active = (*service(ctx).active())["id"].get<int64_t>();
      on_reader(ctx, ex, [rq, active](storage::Db& db) {
        only(rq.query, {"with"});
        const int64_t a = int_param(rq, "id", 1);
        if (!rq.query.count("with") && !active) throw ApiError(400, "no active calibration: give 'with'", "with");
        const int64_t b = rq.query.count("with") ? to_int(rq.query, "with", 0, 1, INT64_MAX) : *active;
        const auto ra = record_or_404(db, a), rb = record_or_404(db, b);
        return Response::json(200, {{"a", a}, {"b", b}, {"deltas", calibration::compare(ra, rb)}});
      });
    });
  });
  r.add("POST", "/api/v1/calibrations/{id}/activate", Access::kWrite,
        [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
          guarded(ex, [&] {
            const auto b = body_object(rq);
            const int64_t id = int_param(rq, "id", 1);
            const std::string why = str_field(b, "why", "");
            service(ctx).activate(id, who_of(rq, b), why, [ex](Result<nlohmann::json> res) {
              if (!res) return ex->reply(Response::error(status_for(res.error().code), res.error().message));
              ex->reply(Response::json(200, res.value()));
            });
          });
        });
}

}  // namespace rig::api
