// Control routes: sweep files, validation, submit, pause/resume/abort, e-stop, the operator's
// confirmation, the manual lease with jog and motor test.
#include "request.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

namespace rig::api {

namespace {

// A sweep from a request body: {"file": "demo.json"} (from the sweeps directory only) or
// {"sweep": {...}} inline.
sweep::Sweep sweep_from_body(const ApiContext& ctx, const nlohmann::json& b) {
  if (b.contains("sweep") == b.contains("file"))
    throw ApiError(400, "give exactly one of 'file' (a sweep in the sweeps directory) or 'sweep' (inline)", "sweep");
  try {
    if (b.contains("file")) {
      const std::string f = str_field(b, "file", "");
      if (f.empty() || f.find('/') != std::string::npos || f.find('\\') != std::string::npos || f[0] == '.')
        throw ApiError(400, "field 'file' must be a file name in the sweeps directory, e.g. demo.json", "file");
      const auto path = ctx.sweeps_dir / f;
      std::error_code ec;  // the overload that throws would for a name too long for the filesystem
      if (!std::filesystem::is_regular_file(path, ec)) throw ApiError(404, "no sweep file '" + f + "'", "file");
      return sweep::load_sweep(path.string());
    }
    if (!b["sweep"].is_object()) throw ApiError(400, "field 'sweep' must be an object", "sweep");
    return sweep::sweep_from_json(b["sweep"], "request body");
  } catch (const ApiError&) {
    throw;
  } catch (const std::exception& e) {
    throw ApiError(400, e.what(), "sweep");
  }
}

// Sweep files, validation and submission.
void add_sweep_routes(http::Router& r, ApiContext& ctx) {
  // Reads and plans every sweep file: a reader thread's job, not the I/O thread's (the bench is
  // immutable after start-up, so planning against it from there is safe).
  r.add("GET", "/api/v1/sweeps", Access::kRead, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
    on_reader(ctx, ex, [&ctx](storage::Db&) {
      nlohmann::json list = nlohmann::json::array();
      std::vector<std::filesystem::path> files;
      for (const auto& e : std::filesystem::directory_iterator(ctx.sweeps_dir))
        if (e.path().extension() == ".json") files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) {
        try {
          const auto sw = sweep::load_sweep(f.string());
          const auto plan = sweep::plan(sw, ctx.daemon.bench(), "table", ctx.daemon.bench().stand.height_at_z_min_m);
          list.push_back({{"file", f.filename().string()},
                          {"name", sw.name},
                          {"description", sw.description},
                          {"points", plan.order.size()},
                          {"duration_s", plan.duration_s}});
        } catch (const std::exception& e) {
          list.push_back({{"file", f.filename().string()}, {"error", e.what()}});
        }
      }
      return Response::json(200, {{"sweeps", list}});
    });
  });
  r.add("POST", "/api/v1/sweeps/validate", Access::kRead, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto sw = sweep_from_body(ctx, body_object(rq));
      auto plan = ctx.daemon.dry_run(sw);
      plan["name"] = sw.name;
      ex->reply(Response::json(200, plan));
    });
  });
  r.add("POST", "/api/v1/runs", Access::kWrite, [&ctx](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto b = body_object(rq);
      for (const auto& [k, v] : b.items()) {
        if (k != "file" && k != "sweep" && k != "resume" && k != "operator" && k != "who")
          throw ApiError(400, "unknown field '" + k + "' (file, sweep, resume, operator, who)", k);
      }
      SubmitOptions opt;
      if (b.contains("resume")) {
        if (!b["resume"].is_boolean()) throw ApiError(400, "field 'resume' must be true or false", "resume");
        opt.resume = b["resume"].get<bool>();
      }
      const std::string op = str_field(b, "operator", "prompt");
      if (op != "prompt" && op != "sim")
        throw ApiError(400, "field 'operator' must be \"prompt\" (ask the operator) or \"sim\" (simulated operator)",
                       "operator");
      opt.sim_operator = op == "sim";
      opt.who = who_of(rq, b);
      auto sw = sweep_from_body(ctx, b);
      ctx.daemon.submit(std::move(sw), opt, [ex](Result<nlohmann::json> res) {
        if (!res) return ex->reply(Response::error(status_for(res.error().code), res.error().message));
        ex->reply(Response::json(201, res.value()));
      });
    });
  });
}

// Commands that act on the running sweep or the hardware, and the manual lease.
void add_command_routes(http::Router& r, ApiContext& ctx) {
  Daemon& d = ctx.daemon;
  auto command = [&r, &ctx](const std::string& path, Status (Daemon::*fn)(const std::string&)) {
    r.add("POST", path, Access::kWrite, [&ctx, fn](Request& rq, std::shared_ptr<Exchange> ex) {
      guarded(ex, [&] { ex->reply(from_status((ctx.daemon.*fn)(who_of(rq, body_object(rq))))); });
    });
  };
  command("/api/v1/sweep/pause", &Daemon::pause);
  command("/api/v1/sweep/resume", &Daemon::resume);
  command("/api/v1/sweep/abort", &Daemon::abort);
  command("/api/v1/estop", &Daemon::estop);
  r.add("POST", "/api/v1/prompt/confirm", Access::kWrite, [&d](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto b = body_object(rq);
      ex->reply(from_status(d.confirm(str_field(b, "who", "", true))));
    });
  });
  r.add("POST", "/api/v1/lease", Access::kWrite, [&d](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto b = body_object(rq);
      auto res = d.take_lease(who_of(rq, b), num_field(b, "seconds", 60));
      if (!res) return ex->reply(Response::error(status_for(res.error().code), res.error().message, "seconds"));
      ex->reply(Response::json(201, res.value()));
    });
  });
  r.add("DELETE", "/api/v1/lease/{lease}", Access::kWrite, [&d](Request& rq, std::shared_ptr<Exchange> ex) {
    ex->reply(from_status(d.release_lease(rq.params.at("lease"))));
  });
  r.add("POST", "/api/v1/jog", Access::kWrite, [&d](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto b = body_object(rq);
      const std::string lease = str_field(b, "lease", "", true);
      const double x = num_field(b, "x_mm"), feed = num_field(b, "feed_mm_min", 3000);
      if (!(feed > 0)) throw ApiError(400, "field 'feed_mm_min' must be positive", "feed_mm_min");
      d.jog(lease, x, feed, [ex](Status s) {
        Response res = from_status(s);
        if (!s && s.error().code == Errc::kInvalidArgument) res = Response::error(400, s.error().message, "x_mm");
        ex->reply(std::move(res));
      });
    });
  });
  r.add("POST", "/api/v1/motor-test", Access::kWrite, [&d](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const auto b = body_object(rq);
      ex->reply(from_status(
          d.motor_test(str_field(b, "lease", "", true), num_field(b, "thrust"), num_field(b, "seconds", 2))));
    });
  });
}

// rigd --debug-hooks only: blocks the I/O thread for `seconds` (≤ 5), as a busy host would, so a
// test can show that a stall is measured and recorded and loses nothing the buffers hold.
void add_debug_routes(http::Router& r) {
  r.add("POST", "/api/v1/debug/stall", Access::kWrite, [](Request& rq, std::shared_ptr<Exchange> ex) {
    guarded(ex, [&] {
      const double s = num_field(body_object(rq), "seconds");
      if (!(s > 0 && s <= 5)) throw ApiError(400, "field 'seconds' must be in (0, 5]", "seconds");
      std::this_thread::sleep_for(std::chrono::duration<double>(s));  // deliberately on the I/O thread
      ex->reply(Response::json(200, {{"stalled_s", s}}));
    });
  });
}

}  // namespace

void add_control_routes(http::Router& r, ApiContext& ctx) {
  add_sweep_routes(r, ctx);
  add_command_routes(r, ctx);
  if (ctx.debug_hooks) add_debug_routes(r);
}

}  // namespace rig::api
