#include "rig/jobs/webhook.hpp"

#include "rig/http/client.hpp"
#include "rig/version.hpp"

namespace rig::jobs {

WebhookSender::WebhookSender(WebhookPolicy policy, Done done)
    : policy_(policy), done_(std::move(done)), worker_([this] { run(); }) {}

WebhookSender::~WebhookSender() {
  {
    std::lock_guard l(m_);
    stop_ = true;
  }
  cv_.notify_all();
  worker_.join();
}

void WebhookSender::post(std::string url, nlohmann::json body) {
  {
    std::lock_guard l(m_);
    Delivery d;
    d.url = std::move(url);
    d.body = std::move(body);
    queue_.push_back(std::move(d));
  }
  cv_.notify_all();
}

void WebhookSender::run() {
  for (;;) {
    Delivery d;
    {
      std::unique_lock l(m_);
      cv_.wait(l, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;
      d = std::move(queue_.front());
      queue_.pop_front();
    }
    deliver(d);
    if (done_) done_(d);
  }
}

void WebhookSender::deliver(Delivery& d) {
  const auto url = http::parse_url(d.url);
  if (!url) {
    d.error = "not an http(s) URL: " + d.url;
    return;
  }
  const std::string body = d.body.dump();
  const std::vector<std::string> headers = {std::string("User-Agent: rigd/") + kVersion};
  auto wait = policy_.base_backoff;
  for (d.attempts = 1;; ++d.attempts) {
    auto r = http::request(*url, "POST", "", body, headers, policy_.timeout_s);
    d.status = r ? r->status : 0;
    if (r && r->status >= 200 && r->status < 300) {
      d.error.clear();
      return;
    }
    d.error = r ? "HTTP " + std::to_string(r->status) : r.error().message;
    if (d.attempts >= policy_.max_attempts) return;
    std::unique_lock l(m_);
    if (cv_.wait_for(l, wait, [&] { return stop_; })) {  // rigd stops: give up the back-off
      d.error += " (cancelled after " + std::to_string(d.attempts) + " attempts: rigd stopped)";
      return;
    }
    wait *= 2;
  }
}

}  // namespace rig::jobs
