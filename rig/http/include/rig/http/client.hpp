#pragma once
// A small blocking HTTP(S) client on libcurl for rigctl and the tests: one request per call,
// http:// and https:// (the system's CAs, or Url::ca_file), IPv6 literals ("http://[::1]:8080"),
// proxies from the environment (http_proxy, https_proxy, no_proxy, as curl reads them; never for
// a loopback address), and a line reader for Server-Sent Events. Not for the daemon (which never
// blocks). Thread-safe: each call has its own curl handle.
// Errors: Result with kDisconnected (cannot connect or resolve: names the URL), kTimeout,
// kPermanent (TLS: the certificate is not trusted, or the handshake failed), kTransient
// (malformed or truncated response).

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rig/core/result.hpp"

namespace rig::http {

struct ClientResponse {
  int status = 0;
  std::map<std::string, std::string> headers;  ///< names lower-case
  std::string body;
};

struct Url {
  std::string scheme = "http";     ///< http or https
  std::string host = "127.0.0.1";  ///< a name, an IPv4 address or a bare IPv6 address ("::1")
  uint16_t port = 8080;
  std::string base;     ///< path prefix, normally empty
  std::string ca_file;  ///< https: the CA certificate(s) to trust (PEM); empty: the system's
  /// "scheme://host:port" (IPv6 in brackets), without base.
  std::string origin() const;
};
/// "http[s]://host[:port][/prefix]" (host may be "[v6]") → Url; nullopt if malformed.
std::optional<Url> parse_url(const std::string& s);

/// `extra`: raw header lines ("Authorization: Bearer …"). `timeout_s` bounds the whole exchange.
Result<ClientResponse> request(const Url& url, const std::string& method, const std::string& target,
                               const std::string& body = "", const std::vector<std::string>& extra = {},
                               double timeout_s = 30);

/// GET target with the body streamed to on_body as it arrives (a large export, never held
/// whole); on_body returning false stops it. A non-200 answer's body is in the result's body
/// instead. A body cut short (the server aborted it) is kTransient. `idle_timeout_s`: no byte
/// for that long is kTimeout.
Result<ClientResponse> download(const Url& url, const std::string& target, const std::vector<std::string>& extra,
                                const std::function<bool(std::string_view)>& on_body, double idle_timeout_s = 60);

/// Opens an event stream (GET target) and calls on_event(event, data) per SSE event until it
/// returns false or the stream ends. Returns the HTTP status (200 when the stream ran).
Result<int> stream_events(const Url& url, const std::string& target, const std::vector<std::string>& extra,
                          const std::function<bool(const std::string& event, const std::string& data)>& on_event,
                          double idle_timeout_s = 60);

}  // namespace rig::http
