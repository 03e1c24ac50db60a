// Webhooks against a small HTTP receiver in the test: retried with back-off until a 2xx, the JSON
// summary delivered as sent; an unreachable receiver and a bad URL reported, not thrown.
#include <catch2/catch.hpp>
#include <future>

#include "http_receiver.hpp"
#include "rig/jobs/webhook.hpp"

namespace {

using rig::test::Receiver;

rig::jobs::Delivery send(const std::string& url, const nlohmann::json& body, int attempts) {
  std::promise<rig::jobs::Delivery> got;
  rig::jobs::WebhookPolicy p;
  p.max_attempts = attempts;
  p.base_backoff = std::chrono::milliseconds(10);
  p.timeout_s = 5;
  rig::jobs::WebhookSender s(p, [&](const rig::jobs::Delivery& d) { got.set_value(d); });
  s.post(url, body);
  return got.get_future().get();
}

}  // namespace

TEST_CASE("a webhook is retried with back-off until the receiver takes it") {
  Receiver rx({500, 503, 200});
  const nlohmann::json summary = {{"job", "nightly-demo"}, {"run", 12}, {"outcome", "pass"}};
  const auto d = send(rx.url(), summary, 5);
  CHECK(d.delivered());
  CHECK(d.attempts == 3);
  CHECK(d.status == 200);
  const auto reqs = rx.requests();
  REQUIRE(reqs.size() == 3);
  for (const auto& r : reqs) {
    CHECK(r.rfind("POST /hooks/batrig HTTP/1.1\r\n", 0) == 0);
    CHECK_THAT(r, Catch::Contains("Content-Type: application/json"));
    CHECK(nlohmann::json::parse(r.substr(r.find("\r\n\r\n") + 4)) == summary);
  }
}

TEST_CASE("a webhook that never gets through reports its last error after its attempts") {
  Receiver rx({500});
  const auto refused = send(rx.url(), {{"run", 1}}, 3);
  CHECK_FALSE(refused.delivered());
  CHECK(refused.attempts == 3);
  CHECK(refused.error == "HTTP 500");
  CHECK(rx.requests().size() == 3);
  const auto unreachable = send("http://127.0.0.1:1/x", {{"run", 1}}, 2);
  CHECK(unreachable.attempts == 2);
  CHECK_THAT(unreachable.error, Catch::Contains("cannot reach"));
  const auto bad = send("ftp://lab/x", {{"run", 1}}, 2);
  CHECK(bad.attempts == 0);
  CHECK_THAT(bad.error, Catch::Contains("not an http(s) URL"));
}
