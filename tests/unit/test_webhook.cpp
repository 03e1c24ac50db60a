// Webhooks against a small HTTP receiver in the test: retried with back-off until a 2xx, the JSON
// summary delivered as sent; an unreachable receiver and a bad URL reported, not thrown.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#include "rig/jobs/webhook.hpp"

namespace {

/// Answers each POST with the next status of `script` (the last one repeats), keeping the bodies.
class Receiver {
 public:
  explicit Receiver(std::vector<int> script) : script_(std::move(script)) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t n = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    REQUIRE(::listen(fd_, 8) == 0);
    thread_ = std::thread([this] { serve(); });
  }
  ~Receiver() {
    ::shutdown(fd_, SHUT_RDWR);
    ::close(fd_);
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/hooks/batrig"; }
  std::vector<std::string> requests() {
    std::lock_guard l(m_);
    return requests_;
  }

 private:
  void serve() {
    for (std::size_t i = 0;; ++i) {
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) return;
      std::string req;
      char b[4096];
      for (;;) {  // headers, then Content-Length bytes of body
        const auto head_end = req.find("\r\n\r\n");
        if (head_end != std::string::npos) {
          const auto cl = req.find("Content-Length: ");
          const std::size_t len = cl == std::string::npos ? 0 : std::stoul(req.substr(cl + 16));
          if (req.size() >= head_end + 4 + len) break;
        }
        const ssize_t n = ::read(c, b, sizeof b);
        if (n <= 0) break;
        req.append(b, static_cast<std::size_t>(n));
      }
      {
        std::lock_guard l(m_);
        requests_.push_back(req);
      }
      const int status = script_[std::min(i, script_.size() - 1)];
      const std::string res =
          "HTTP/1.1 " + std::to_string(status) + " X\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
      (void)!::write(c, res.data(), res.size());
      ::close(c);
    }
  }
  std::vector<int> script_;
  int fd_ = -1;
  uint16_t port_ = 0;
  std::mutex m_;
  std::vector<std::string> requests_;
  std::thread thread_;
};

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
