#pragma once
// A small blocking HTTP/1.1 client over POSIX sockets for rigctl and the tests: one request per
// connection (Connection: close), Content-Length or chunked bodies, and a line reader for
// Server-Sent Events. Not for the daemon (which never blocks).
// Errors: Result with kDisconnected (cannot connect: names host and port), kTimeout,
// kTransient (malformed response).

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rig/core/result.hpp"

namespace rig::http {

struct ClientResponse {
  int status = 0;
  std::map<std::string, std::string> headers;  ///< names lower-case
  std::string body;
};

struct Url {
  std::string host = "127.0.0.1";
  uint16_t port = 8080;
  std::string base;  ///< path prefix, normally empty
};
/// "http://host:port[/prefix]" → Url; nullopt if not http:// with a port-able host.
std::optional<Url> parse_url(const std::string& s);

/// `extra`: raw header lines ("Authorization: Bearer …"). `timeout_s` bounds the whole exchange.
Result<ClientResponse> request(const Url& url, const std::string& method, const std::string& target,
                               const std::string& body = "", const std::vector<std::string>& extra = {},
                               double timeout_s = 30);

/// Opens an event stream (GET target) and calls on_event(event, data) per SSE event until it
/// returns false or the stream ends. Returns the HTTP status (200 when the stream ran).
Result<int> stream_events(const Url& url, const std::string& target, const std::vector<std::string>& extra,
                          const std::function<bool(const std::string& event, const std::string& data)>& on_event,
                          double idle_timeout_s = 60);

}  // namespace rig::http
