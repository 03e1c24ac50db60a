#pragma once
// Test support: a small HTTP receiver on a free loopback port (a webhook's far end). It answers
// each request with the next status of its script (the last one repeats) and keeps the requests
// as received; wait_for() synchronises on their arrival.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace rig::test {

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
  /// Waits until `n` requests have arrived; false at the deadline.
  bool wait_for(std::size_t n, double deadline_s) {
    std::unique_lock l(m_);
    return cv_.wait_for(l, std::chrono::duration<double>(deadline_s), [&] { return requests_.size() >= n; });
  }
  /// A request's body (after the blank line).
  static std::string body(const std::string& request) { return request.substr(request.find("\r\n\r\n") + 4); }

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
      cv_.notify_all();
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
  std::condition_variable cv_;
  std::vector<std::string> requests_;
  std::thread thread_;
};

}  // namespace rig::test
