#include "api.hpp"

#include <cerrno>
#include <fstream>
#include <functional>
#include <sstream>

#include <boost/asio/post.hpp>

#include "api_queries.hpp"

namespace rig::app {
namespace asio = boost::asio;
using api::ApiError;
using http::Access;
using http::Exchange;
using http::Request;
using http::Response;

namespace {

int status_for(Errc e) {
  switch (e) {
    case Errc::kInvalidArgument:
      return 400;
    case Errc::kRejected:
      return 409;
    case Errc::kTimeout:
      return 504;
    default:
      return 500;
  }
}

Response from_status(const Status& s) {
  if (s) return Response::json(200, {{"ok", true}});
  return Response::error(status_for(s.error().code), s.error().message);
}

nlohmann::json body_object(const Request& rq) {
  const std::string ct = rq.header("content-type");
  if (!rq.body.empty() && !ct.empty() && ct.find("application/json") == std::string::npos)
    throw ApiError(415, "the body must be JSON (Content-Type: application/json), not '" + ct + "'");
  if (rq.body.empty()) return nlohmann::json::object();
  auto j = nlohmann::json::parse(rq.body, nullptr, false);
  if (j.is_discarded()) throw ApiError(400, "the body is not valid JSON");
  if (!j.is_object()) throw ApiError(400, "the body must be a JSON object");
  return j;
}

std::string str_field(const nlohmann::json& b, const std::string& k, const std::string& def, bool required = false) {
  if (!b.contains(k)) {
    if (required) throw ApiError(400, "field '" + k + "' is required", k);
    return def;
  }
  if (!b[k].is_string()) throw ApiError(400, "field '" + k + "' must be a string", k);
  return b[k].get<std::string>();
}

double num_field(const nlohmann::json& b, const std::string& k, std::optional<double> def = std::nullopt) {
  if (!b.contains(k)) {
    if (!def) throw ApiError(400, "field '" + k + "' is required", k);
    return *def;
  }
  if (!b[k].is_number()) throw ApiError(400, "field '" + k + "' must be a number", k);
  return b[k].get<double>();
}

// A path parameter that must be an integer ≥ `min` (ids from 1, sequence numbers from 0).
int64_t int_param(const Request& rq, const std::string& name, int64_t min) {
  const std::string& s = rq.params.at(name);
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno != 0 || v < min)
    throw ApiError(400, "'" + name + "' must be an integer >= " + std::to_string(min), name);
  return v;
}

std::string who_of(const Request& rq, const nlohmann::json& b) {
  std::string who = str_field(b, "who", rq.header("x-operator"));
  return who.empty() ? "api" : who.substr(0, 64);
}

// Runs a handler body, turning ApiError and other exceptions into the API's error replies.
template <class F>
void guarded(const std::shared_ptr<Exchange>& ex, F f) {
  try {
    f();
  } catch (const ApiError& e) {
    ex->reply(Response::error(e.status, e.what(), e.field));
  } catch (const std::exception& e) {
    ex->reply(Response::error(500, std::string("internal error: ") + e.what()));
  }
}

// A query on a reader thread; the reply goes back through the I/O thread.
template <class F>
void on_reader(ApiContext& ctx, const std::shared_ptr<Exchange>& ex, F f) {
  const bool queued = ctx.readers.post([&io = ctx.io, ex, f](storage::Db& db) {
    Response r;
    try {
      r = f(db);
    } catch (const ApiError& e) {
      r = Response::error(e.status, e.what(), e.field);
    } catch (const std::exception& e) {
      r = Response::error(500, std::string("internal error: ") + e.what());
    }
    asio::post(io, [ex, r = std::move(r)]() mutable { ex->reply(std::move(r)); });
  });
  if (!queued) ex->reply(Response::error(503, "too many queries queued; retry shortly"));
}

std::string sse(const Event& e) {
  return "id: " + std::to_string(e.id) + "\nevent: " + e.kind + "\ndata: " + e.to_json().dump() + "\n\n";
}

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
      if (!std::filesystem::is_regular_file(path)) throw ApiError(404, "no sweep file '" + f + "'", "file");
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

std::string metrics_text(const ApiContext& ctx) {
  const auto& c = ctx.daemon.counters();
  std::ostringstream o;
  auto metric = [&](const char* name, const char* type, const char* help, double v) {
    o << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n" << name << " " << v << "\n";
  };
  metric("rigd_pulses_total", "counter", "Raw pulse records received from the kit.", static_cast<double>(c.pulses));
  metric("rigd_mocap_samples_total", "counter", "Mocap frames recorded.", static_cast<double>(c.mocap_samples));
  metric("rigd_telemetry_samples_total", "counter", "Crazyflie log samples recorded.",
         static_cast<double>(c.telemetry_samples));
  o << "# HELP rigd_points_total Sweep points committed, by status.\n# TYPE rigd_points_total counter\n"
    << "rigd_points_total{status=\"done\"} " << c.points_done << "\nrigd_points_total{status=\"failed\"} "
    << c.points_failed << "\n";
  metric("rigd_runs_started_total", "counter", "Runs started or resumed.", static_cast<double>(c.runs_started));
  metric("rigd_estops_total", "counter", "E-stops.", static_cast<double>(c.estops));
  metric("rigd_pulse_pair_rate", "gauge", "Pulse pairs per second over the last point.", c.last_pair_rate);
  metric("rigd_writer_queue_depth", "gauge", "Jobs waiting for the SQLite writer thread.",
         static_cast<double>(ctx.daemon.writer().queue_depth()));
  metric("rigd_writer_queue_max", "gauge", "Deepest the writer queue has been.",
         static_cast<double>(ctx.daemon.writer().max_queue_depth()));
  metric("rigd_reader_queue_depth", "gauge", "Queries waiting for a reader thread.",
         static_cast<double>(ctx.readers.queue_depth()));
  metric("rigd_sweep_running", "gauge", "1 while a sweep runs.", ctx.daemon.busy() ? 1 : 0);
  const auto st = ctx.daemon.status();
  o << "# HELP rigd_device_health Device health: 0 ok, 1 degraded, 2 faulted.\n# TYPE rigd_device_health gauge\n";
  for (const auto& [dev, d] : st["devices"].items()) {
    const std::string h = d["health"];
    o << "rigd_device_health{device=\"" << dev << "\"} " << (h == "ok" ? 0 : h == "degraded" ? 1 : 2) << "\n";
  }
  if (ctx.server) o << ctx.server->prometheus();
  return o.str();
}

void send_heartbeats(ApiContext& ctx) {
  ctx.heartbeat->expires_after(std::chrono::seconds(15));
  ctx.heartbeat->async_wait([&ctx](boost::system::error_code ec) {
    if (ec) return;
    for (const auto& s : ctx.streams) s->send(": keep-alive\n\n");
    send_heartbeats(ctx);
  });
}

}  // namespace

void add_api_routes(http::Router& r, ApiContext& ctx) {
  Daemon& d = ctx.daemon;
  ctx.heartbeat = std::make_unique<asio::steady_timer>(ctx.io);
  send_heartbeats(ctx);

  r.add("GET", "/healthz", Access::kRead, [&d](Request&, std::shared_ptr<Exchange> ex) {
    const auto st = d.status();
    const bool ok = st.value("bring_up_error", "").empty();
    ex->reply(Response::json(ok ? 200 : 503, {{"ok", ok}, {"state", st["state"]}, {"devices_up", st["devices_up"]}}));
  });
  r.add("GET", "/metrics", Access::kRead, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
    Response res;
    res.content_type = "text/plain; version=0.0.4";
    res.body = metrics_text(ctx);
    ex->reply(std::move(res));
  });
  // The document is static: read once, not per request on the I/O thread.
  std::string doc;
  if (std::ifstream in(ctx.openapi); in) doc.assign(std::istreambuf_iterator<char>(in), {});
  r.add("GET", "/api/v1/openapi.json", Access::kRead, [doc](Request&, std::shared_ptr<Exchange> ex) {
    if (doc.empty()) return ex->reply(Response::error(404, "the OpenAPI document is not installed"));
    Response res;
    res.body = doc;
    ex->reply(std::move(res));
  });
  r.add("GET", "/api/v1/status", Access::kRead,
        [&d](Request&, std::shared_ptr<Exchange> ex) { ex->reply(Response::json(200, d.status())); });

  // Live events. A client that reconnects sends Last-Event-ID (EventSource does) and gets what
  // it missed, as far as the last 256 events reach.
  r.add("GET", "/api/v1/events", Access::kRead, [&ctx, &d](Request& rq, std::shared_ptr<Exchange> ex) {
    uint64_t after = 0;
    const std::string last =
        rq.header("last-event-id").empty() ? rq.q("after").value_or("") : rq.header("last-event-id");
    if (!last.empty()) after = std::strtoull(last.c_str(), nullptr, 10);
    auto s = ex->stream("text/event-stream");
    if (!s) return;
    s->send("retry: 2000\n\nevent: status\ndata: " + d.status().dump() + "\n\n");
    for (const auto& e : d.recent_events())
      if (e.id > after) s->send(sse(e));
    ctx.streams.insert(s);
    const int id = d.subscribe([s](const Event& e) { s->send(sse(e)); });
    std::weak_ptr<http::Stream> ws = s;
    s->on_close([&ctx, &d, id, ws]() {
      d.unsubscribe(id);
      if (auto sp = ws.lock()) ctx.streams.erase(sp);
    });
  });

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

  // Queries (reader threads; parameters are checked there too, so a bad one is a 400 from there).
  auto query = [&r, &ctx](const std::string& pattern, std::function<Response(storage::Db&, const Request&)> f) {
    r.add("GET", pattern, Access::kRead, [&ctx, f](Request& rq, std::shared_ptr<Exchange> ex) {
      on_reader(ctx, ex, [f, rq](storage::Db& db) { return f(db, rq); });
    });
  };
  query("/api/v1/runs",
        [](storage::Db& db, const Request& rq) { return Response::json(200, api::list_runs(db, rq.query)); });
  query("/api/v1/runs/{id}", [](storage::Db& db, const Request& rq) {
    return Response::json(200, api::get_run(db, int_param(rq, "id", 1)));
  });
  query("/api/v1/runs/{id}/events", [](storage::Db& db, const Request& rq) {
    return Response::json(200, api::run_events(db, int_param(rq, "id", 1), rq.query));
  });
  query("/api/v1/runs/{id}/export", [](storage::Db& db, const Request& rq) {
    const int64_t id = int_param(rq, "id", 1);
    for (const auto& [k, v] : rq.query)
      if (k != "format") throw ApiError(400, "unknown query parameter '" + k + "' (allowed: format)", k);
    const std::string fmt = rq.q("format").value_or("json");
    Response res;
    res.body = api::export_run(db, id, fmt, res.content_type);
    res.headers.push_back(
        {"Content-Disposition", "attachment; filename=\"run-" + std::to_string(id) + "." + fmt + "\""});
    return res;
  });
  query("/api/v1/points/{id}/series", [](storage::Db& db, const Request& rq) {
    return Response::json(200, api::point_series(db, int_param(rq, "id", 1), rq.query));
  });
  query("/api/v1/points/{id}/pulses/{seq}", [](storage::Db& db, const Request& rq) {
    return Response::json(200, api::pulse_record(db, int_param(rq, "id", 1), int_param(rq, "seq", 0)));
  });
}

}  // namespace rig::app
