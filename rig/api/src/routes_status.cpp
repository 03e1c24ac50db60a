// Status routes: /healthz, Prometheus /metrics, the status object and the OpenAPI document.
#include "request.hpp"

#include <fstream>
#include <iterator>

#include "metrics.hpp"

namespace rig::api {

void add_status_routes(http::Router& r, ApiContext& ctx) {
  Daemon& d = ctx.daemon;
  r.add("GET", "/healthz", Access::kMonitor, [&d](Request&, std::shared_ptr<Exchange> ex) {
    const auto st = d.status();
    const bool ok = st.value("bring_up_error", "").empty();
    ex->reply(Response::json(ok ? 200 : 503, {{"ok", ok}, {"state", st["state"]}, {"devices_up", st["devices_up"]}}));
  });
  r.add("GET", "/metrics", Access::kMonitor, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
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
  r.add("GET", "/api/v1/status", Access::kRead, [&d, &ctx](Request&, std::shared_ptr<Exchange> ex) {
    nlohmann::json st = d.status();
    if (ctx.health) st["rig_health"] = ctx.health->state().to_json();  // docs/health.md
    ex->reply(Response::json(200, st));
  });
}

}  // namespace rig::api
