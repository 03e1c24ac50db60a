#pragma once
// rigd's HTTP/1.1 server (Boost.Beast, on the daemon's io_context). Keep-alive sessions; each
// request is parsed with header and body limits and a read timeout, authorised, then routed to a
// handler (Router) or, for GET outside /api, served from the static root.
//
// Security: binds to the configured address (127.0.0.1 by default); routes with Access::kWrite
// need "Authorization: Bearer <token>", kRead routes too when `protect_reads`; a static path is
// resolved and must stay inside its root (no "..", no symlink escape); CORS headers only when
// `cors_origin` is set. Oversize bodies get 413, slow requests are cut off at the timeout.
//
// Threading: I/O thread only. Errors: start() returns a Status naming the address.

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>

#include "rig/core/result.hpp"
#include "rig/http/router.hpp"

namespace rig::http {

struct ServerConfig {
  std::string address = "127.0.0.1";
  uint16_t port = 8080;  ///< 0: any free port (tests); port() tells which
  std::string token;     ///< empty: writes are refused (403) rather than open
  bool protect_reads = false;
  bool protect_monitoring = false;  ///< /healthz and /metrics (Access::kMonitor) need the token too
  std::string cors_origin;          ///< empty: no CORS headers
  std::size_t body_limit = 1 << 20, header_limit = 16 << 10;
  double request_timeout_s = 10;
  /// URL prefix → directory, longest prefix first wins ("/" → web/).
  std::vector<std::pair<std::string, std::filesystem::path>> static_roots;
};

/// Request latency per route pattern, for Prometheus (cumulative histogram buckets in seconds).
struct LatencyStats {
  static constexpr std::array<double, 9> kBuckets = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5};
  std::array<uint64_t, kBuckets.size() + 1> counts{};
  double sum_s = 0;
  uint64_t n = 0;
  void add(double s);
};

class Server {
 public:
  Server(boost::asio::io_context& io, ServerConfig cfg, Router& router);
  ~Server();
  Status start();
  void stop();
  uint16_t port() const;
  /// Prometheus text for the server's own metrics (requests by status, latency by route).
  std::string prometheus() const;
  std::size_t open_streams() const;

  struct Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace rig::http
