#include "status_push.hpp"

namespace rig::api {

namespace {
constexpr auto kCoalesce = std::chrono::milliseconds(50);
constexpr auto kTick = std::chrono::seconds(1);
}  // namespace

StatusPush::StatusPush(ApiContext& ctx) : ctx_(ctx), soon_(ctx.io), tick_(ctx.io) {
  sub_ = ctx.daemon.subscribe([this](const daemon::Event&) { push_soon(); });
  on_tick();
}

StatusPush::~StatusPush() {
  ctx_.daemon.unsubscribe(sub_);
}

void StatusPush::push_soon() {
  if (soon_pending_) return;
  soon_pending_ = true;
  soon_.expires_after(kCoalesce);
  soon_.async_wait([this](boost::system::error_code ec) {
    if (ec) return;  // cancelled: this may be gone
    soon_pending_ = false;
    push_if_changed();
  });
}

void StatusPush::on_tick() {
  tick_.expires_after(kTick);
  tick_.async_wait([this](boost::system::error_code ec) {
    if (ec) return;
    push_if_changed();
    on_tick();
  });
}

void StatusPush::push_if_changed() {
  if (ctx_.streams.empty()) return;
  std::string now = ctx_.daemon.status().dump();
  if (now == last_) return;
  // A copy: a send to a client that stopped reading closes its stream, which erases it from
  // ctx_.streams (on_close) while this loop would still be walking the set.
  const auto streams = ctx_.streams;
  for (const auto& s : streams) s->send("event: status\ndata: " + now + "\n\n");
  last_ = std::move(now);
}

void StatusPush::stream_opened() {
  last_.clear();  // it got its own snapshot; the next push goes to all, even if back to last_
}

}  // namespace rig::api
