// The live event stream (Server-Sent Events) and its keep-alives.
#include "request.hpp"
#include "status_push.hpp"

#include <boost/asio/steady_timer.hpp>

#include "rig/http/server.hpp"

namespace rig::api {

namespace {

// Long enough to open the stream after asking; the page asks again for each reconnect.
constexpr double kTicketTtlS = 60;

std::string sse(const Event& e) {
  return "id: " + std::to_string(e.id) + "\nevent: " + e.kind + "\ndata: " + e.to_json().dump() + "\n\n";
}

void send_heartbeats(ApiContext& ctx) {
  ctx.heartbeat->expires_after(std::chrono::seconds(15));
  ctx.heartbeat->async_wait([&ctx](boost::system::error_code ec) {
    if (ec) return;
    const auto streams = ctx.streams;  // a copy: a send may close a stream, erasing it from the set
    for (const auto& s : streams) s->send(": keep-alive\n\n");
    send_heartbeats(ctx);
  });
}

}  // namespace

void add_event_routes(http::Router& r, ApiContext& ctx) {
  Daemon& d = ctx.daemon;
  ctx.heartbeat = std::make_unique<asio::steady_timer>(ctx.io);
  send_heartbeats(ctx);
  ctx.status_push = std::make_unique<StatusPush>(ctx);
  // A ticket for the page's EventSource when reads are protected (it cannot send the token).
  r.add("POST", "/api/v1/events/ticket", Access::kRead, [&ctx](Request&, std::shared_ptr<Exchange> ex) {
    if (!ctx.server) return ex->reply(Response::error(503, "no HTTP server"));
    ex->reply(Response::json(200, {{"ticket", ctx.server->mint_ticket(kTicketTtlS)}, {"expires_in_s", kTicketTtlS}}));
  });
  // Live events. A client that reconnects sends Last-Event-ID (EventSource does) and gets what
  // it missed, as far as the last 256 events reach.
  r.add("GET", "/api/v1/events", Access::kStream, [&ctx, &d](Request& rq, std::shared_ptr<Exchange> ex) {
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
    ctx.status_push->stream_opened();
    const int id = d.subscribe([s](const Event& e) { s->send(sse(e)); });
    std::weak_ptr<http::Stream> ws = s;
    s->on_close([&ctx, &d, id, ws]() {
      d.unsubscribe(id);
      if (auto sp = ws.lock()) ctx.streams.erase(sp);
    });
  });
}

}  // namespace rig::api
