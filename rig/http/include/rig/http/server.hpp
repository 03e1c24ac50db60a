#pragma once
// rigd's HTTP/1.1 server (Boost.Beast, on the daemon's io_context). Keep-alive sessions; each
// request is parsed with header and body limits and a read timeout, authorised, then routed to a
// handler (Router) or, for GET outside /api, served from the static root.
//
// TLS: with tls_cert and tls_key the listener speaks HTTPS only (TLS 1.2 or later, OpenSSL via
// Beast's ssl_stream); a failed handshake (a plain-HTTP client, a bad certificate) is logged and
// the connection closed. Every answered request is logged at info on the "access" logger:
// remote, method, path, route, status, bytes, milliseconds and whether a token was presented
// (never the token itself).
//
// Security: binds to the configured address (127.0.0.1 by default); routes with Access::kWrite
// need "Authorization: Bearer <token>", kRead routes too when `protect_reads`; a static path is
// resolved and must stay inside its root (no "..", no symlink escape); CORS headers only when
// `cors_origin` is set. Oversize bodies get 413, slow requests are cut off at the timeout.
//
// Threading: I/O thread only. Errors: start() returns a Status naming the address, or the
// certificate or key file that could not be loaded.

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
  std::filesystem::path tls_cert;   ///< PEM chain; with tls_key: HTTPS only. Empty: plain HTTP
  std::filesystem::path tls_key;    ///< PEM private key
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
  /// A ticket for Access::kStream requests within `ttl_s`: "<expiry>.<HMAC-SHA256>" (expiry on
  /// the steady clock), signed with a key made at start-up (a restart voids every ticket); it
  /// carries no token, so a URL that leaks (a proxy's log) grants reads for ttl_s at most.
  std::string mint_ticket(double ttl_s) const;

  struct Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace rig::http
