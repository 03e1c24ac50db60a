// Job routes: the nightly jobs (rig/jobs/job_runner.hpp) and their history. The list and the
// commands run on the I/O thread (the runner lives there); the history is a query on a reader.
// Under --debug-hooks, POST /api/v1/debug/clock sets the job clock, so a test drives a schedule.
#include "query_params.hpp"
#include "request.hpp"
#include "rig/core/time.hpp"
#include "rig/jobs/job_store.hpp"

namespace rig::api {

namespace {

jobs::JobRunner& runner(ApiContext& ctx) {
  if (!ctx.jobs) throw ApiError(409, "this rigd runs no jobs (it was started with --run and without --serve)");
  return *ctx.jobs;
}

void add_job_commands(http::Router& r, ApiContext& ctx) {
  auto command = [&r, &ctx](const std::string& verb,
                            std::function<Status(jobs::JobRunner&, const std::string&, const std::string&)> f) {
    r.add("POST", "/api/v1/jobs/{name}/" + verb, Access::kWrite, [&ctx, f](Request& rq, std::shared_ptr<Exchange> ex) {
      guarded(ex, [&] {
        const auto b = body_object(rq);
        ex->reply(from_status(f(runner(ctx), rq.params.at("name"), who_of(rq, b))));
      });
    });
  };
  command("run", [](jobs::JobRunner& j, const std::string& n, const std::string& who) { return j.run_now(n, who); });
  command("enable",
          [](jobs::JobRunner& j, const std::string& n, const std::string& who) { return j.set_enabled(n, true, who); });
  command("disable", [](jobs::JobRunner& j, const std::string& n, const std::string& who) {
    return j.set_enabled(n, false, who);
  });
  r.add("DELETE", "/api/v1/jobs/{name}", Access::kWrite, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] { ex->reply(from_status(runner(ctx).remove(rq.params.at("name"), who_of(rq, {})))); });
  });
  r.add("POST", "/api/v1/jobs", Access::kWrite, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      auto b = body_object(rq);
      const std::string who = who_of(rq, b);
      b.erase("who");
      auto res = runner(ctx).add(b, who);
      if (!res) return ex->reply(Response::error(status_for(res.error().code), res.error().message));
      ex->reply(Response::json(201, res.value()));
    });
  });
}

void add_job_queries(http::Router& r, ApiContext& ctx) {
  r.add("GET", "/api/v1/jobs", Access::kRead, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      auto& j = runner(ctx);
      ex->reply(Response::json(200, {{"now", iso_utc(j.now())}, {"jobs", j.list()}, {"problems", j.problems()}}));
    });
  });
  r.add("GET", "/api/v1/jobs/{name}", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      auto res = runner(ctx).get(rq.params.at("name"));
      if (!res) return ex->reply(Response::error(status_for(res.error().code), res.error().message));
      on_reader(ctx, ex, [job = res.value()](storage::Db& db) {
        nlohmann::json out = job;
        out["history"] = jobs::job_history(db, job["name"], 20, std::nullopt);
        return Response::json(200, out);
      });
    });
  });
  // Every job's decisions and outcomes, newest first: ?job=NAME&limit=N&before=ID.
  r.add("GET", "/api/v1/job-history", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    on_reader(ctx, ex, [q = rq.query](storage::Db& db) {
      only(q, {"job", "limit", "before"});
      std::optional<int64_t> before;
      if (q.count("before")) before = to_int(q, "before", 0, 1, INT64_MAX);
      const auto job = q.count("job") ? q.at("job") : std::string();
      const int limit = static_cast<int>(to_int(q, "limit", 50, 1, 1000));
      auto rows = jobs::job_history(db, job, limit, before);
      nlohmann::json out = {{"history", rows}, {"next_before", nullptr}};
      if (static_cast<int>(rows.size()) == limit && limit > 0) out["next_before"] = rows.back()["id"];
      return Response::json(200, out);
    });
  });
}

// rigd --debug-hooks only: {"now": "2026-12-19T01:59:58Z"} moves the job clock there (it then
// runs on from that instant); the runner plans at once.
void add_job_debug_routes(http::Router& r, ApiContext& ctx) {
  r.add("POST", "/api/v1/debug/clock", Access::kWrite, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const std::string now = str_field(body_object(rq), "now", "", true);
      const auto t = parse_iso_utc(now);
      if (!t) throw ApiError(400, "field 'now' must be an instant like 2026-12-19T01:59:58Z", "now");
      if (!ctx.set_job_clock) throw ApiError(409, "this rigd runs no jobs");
      ctx.set_job_clock(*t);
      ex->reply(Response::json(200, {{"now", iso_utc(runner(ctx).now())}}));
    });
  });
}

}  // namespace

void add_job_routes(http::Router& r, ApiContext& ctx) {
  add_job_commands(r, ctx);
  add_job_queries(r, ctx);
  if (ctx.debug_hooks) add_job_debug_routes(r, ctx);
}

}  // namespace rig::api
