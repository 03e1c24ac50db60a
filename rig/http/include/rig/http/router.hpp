#pragma once
// The HTTP layer's plain types, free of Beast so that route handlers and their tests don't pull
// Beast into every translation unit (server.cpp is the only one that includes it).
//
// A Handler gets the request and an Exchange, and replies exactly once through it, now or later
// (handlers that query SQLite reply from the I/O thread after a reader thread is done). A handler
// may instead open a Stream (Server-Sent Events) and keep sending until the client goes away, or
// a ChunkedBody that it fills as its producer makes the data.
// Threading: everything here is used on the I/O thread only.

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace rig::http {

struct Request {
  std::string method, target, path;                           ///< path: decoded, without the query
  std::map<std::string, std::string> query, params, headers;  ///< header names lower-case
  std::string body, remote;
  std::optional<std::string> q(const std::string& name) const;
  std::string header(const std::string& lower_name) const;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  static Response json(int status, const nlohmann::json& body);
  /// {"error": {"status": N, "message": "…", "field": "…"}}: the API's one error shape.
  static Response error(int status, const std::string& message, const std::string& field = "");
};

class Stream {
 public:
  virtual ~Stream() = default;
  /// Queues bytes for the client (an SSE event: "id: …\nevent: …\ndata: …\n\n"). A client that
  /// falls too far behind is disconnected.
  virtual void send(std::string data) = 0;
  virtual bool closed() const = 0;
  /// Called once when the client disconnects or the server stops.
  virtual void on_close(std::function<void()> f) = 0;
};

/// A response body sent as it is produced (Transfer-Encoding: chunked), for exports too large to
/// hold in memory. write() queues one chunk and calls `sent` once it is on the wire: the
/// producer's cue for the next, so at most what it has in flight is buffered. end() sends the
/// last chunk and closes the connection; abort() closes it without one, so the client sees the
/// body cut short (an error midway). A client that goes away, or stops reading for the request
/// timeout × 3, closes it (closed(), on_close).
class ChunkedBody {
 public:
  virtual ~ChunkedBody() = default;
  virtual void write(std::string data, std::function<void()> sent) = 0;
  virtual void end() = 0;
  virtual void abort() = 0;
  virtual bool closed() const = 0;
  /// Called once when the client disconnects, the body is aborted or the server stops.
  virtual void on_close(std::function<void()> f) = 0;
};

class Exchange {
 public:
  virtual ~Exchange() = default;
  virtual void reply(Response r) = 0;
  virtual std::shared_ptr<Stream> stream(const std::string& content_type) = 0;
  /// Starts a chunked response with head's status, content type and headers (its body unused).
  virtual std::shared_ptr<ChunkedBody> chunked(const Response& head) = 0;
};

/// Who may call a route. kRead: open unless reads are protected; kWrite (moves hardware or
/// changes data): always needs the bearer token; kMonitor (health, metrics): open unless
/// monitoring is protected, so a scraper needs no API token; kStream: as kRead, and when reads
/// are protected a "?ticket=" from Server::mint_ticket also admits (a browser's EventSource
/// cannot send an Authorization header).
enum class Access { kRead, kWrite, kMonitor, kStream };

using Handler = std::function<void(Request&, std::shared_ptr<Exchange>)>;

struct Route {
  std::string method, pattern;  ///< pattern segments "{name}" capture one path segment
  Access access = Access::kRead;
  Handler handler;
};

class Router {
 public:
  void add(std::string method, std::string pattern, Access access, Handler h);
  struct Match {
    const Route* route = nullptr;
    std::map<std::string, std::string> params;
    bool path_known = false;  ///< some route has this path (another method): 405, not 404
  };
  /// `path` as it arrived, still percent-encoded: it is split into segments first and each
  /// segment decoded, so a parameter may hold an encoded '/' ("%2F") without changing the route.
  /// A segment with a malformed escape matches no route.
  Match match(const std::string& method, const std::string& path) const;
  const std::vector<Route>& routes() const { return routes_; }

 private:
  std::vector<Route> routes_;
};

/// Percent-decoding; nullopt for malformed escapes. `plus_space`: '+' means ' ' (query strings).
std::optional<std::string> url_decode(std::string_view s, bool plus_space);
/// "a=1&b=x%20y" → {a:1, b:"x y"}; nullopt for malformed escapes.
std::optional<std::map<std::string, std::string>> parse_query(std::string_view q);

}  // namespace rig::http
