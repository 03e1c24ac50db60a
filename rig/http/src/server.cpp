// The only translation unit of rigd that includes Beast (compile time: see the design card).
#include "rig/http/server.hpp"

#include <chrono>
#include <cstdio>
#include <deque>
#include <fstream>
#include <sstream>

#include <openssl/hmac.h>
#include <openssl/rand.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>

#include "rig/core/time.hpp"
#include "rig/log/log.hpp"

namespace rig::http {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace bh = boost::beast::http;
namespace ssl = boost::asio::ssl;
using tcp = asio::ip::tcp;
namespace fs = std::filesystem;

void LatencyStats::add(double s) {
  std::size_t i = 0;
  while (i < kBuckets.size() && s > kBuckets[i]) ++i;
  ++counts[i];
  sum_s += s;
  ++n;
}

namespace {

const char* mime(const fs::path& p) {
  const std::string e = p.extension().string();
  if (e == ".html") return "text/html; charset=utf-8";
  if (e == ".js" || e == ".mjs") return "text/javascript; charset=utf-8";
  if (e == ".css") return "text/css; charset=utf-8";
  if (e == ".json") return "application/json";
  if (e == ".svg") return "image/svg+xml";
  if (e == ".png") return "image/png";
  if (e == ".ico") return "image/x-icon";
  return "application/octet-stream";
}

bool token_equal(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d |= static_cast<unsigned char>(a[i] ^ b[i]);
  return d == 0;
}

}  // namespace

class SessionBase {
 public:
  virtual ~SessionBase() = default;
  virtual void close() = 0;
  /// One response for the request being handled (or a rejection), then the next read.
  virtual void reply(Response r, const std::string& route, double t0, bool keep_alive, bool head) = 0;
  virtual std::shared_ptr<Stream> open_stream(const std::string& content_type, double t0) = 0;
  virtual std::shared_ptr<ChunkedBody> open_chunked(const Response& head, double t0) = 0;
  /// SSE bytes, in order.
  virtual void push(std::string data) = 0;
  /// One chunk of a chunked body; `sent` once written. last: the final chunk (then close).
  virtual void push_chunk(std::string data, std::function<void()> sent, bool last) = 0;
  /// Closes a chunked body without its final chunk.
  virtual void abort_chunked() = 0;
  /// Chunk framing on the wire: false for an HTTP/1.0 client (the body ends at the close).
  virtual bool framed() const = 0;
};

struct Server::Impl : std::enable_shared_from_this<Server::Impl> {
  Impl(asio::io_context& ioc, ServerConfig c, Router& r)
      : io(ioc), cfg(std::move(c)), router(r), acceptor(ioc), access(log::get("access")) {}
  asio::io_context& io;
  ServerConfig cfg;
  Router& router;
  tcp::acceptor acceptor;
  std::optional<ssl::context> tls;  // set by start() when cfg names a certificate
  std::shared_ptr<spdlog::logger> access;
  std::array<unsigned char, 32> ticket_key{};  // random per process: tickets die with it
  bool stopped = false;
  std::map<std::string, LatencyStats> latency;  // "GET /api/v1/runs/{id}", "static", "unmatched"
  std::map<int, uint64_t> by_status;
  std::size_t streams = 0;
  std::vector<std::weak_ptr<SessionBase>> sessions;

  void accept();
  std::optional<Response> serve_static(const Request& rq) const;
  Status load_tls();
  std::string sign(const std::string& expiry) const;
  bool ticket_valid(const std::string& ticket) const;
};

std::string Server::Impl::sign(const std::string& expiry) const {
  const std::string msg = "rigd-stream-ticket:" + expiry;
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  HMAC(EVP_sha256(), ticket_key.data(), static_cast<int>(ticket_key.size()),
       reinterpret_cast<const unsigned char*>(msg.data()), msg.size(), md, &n);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < n; ++i) {
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

bool Server::Impl::ticket_valid(const std::string& ticket) const {
  const auto dot = ticket.find('.');
  if (dot == std::string::npos) return false;
  const std::string expiry = ticket.substr(0, dot);
  char* end = nullptr;
  const double t = std::strtod(expiry.c_str(), &end);
  if (expiry.empty() || *end || t < steady_now_s()) return false;
  return token_equal(ticket.substr(dot + 1), sign(expiry));
}

namespace {

// What a handler holds of a session that streams (SSE or a chunked body): closed once the client
// goes away or the body ends, then it lets go of the session.
template <class Interface>
class SessionHandle : public Interface {
 public:
  explicit SessionHandle(std::shared_ptr<SessionBase> s) : s_(std::move(s)) {}
  bool closed() const override { return closed_; }
  void on_close(std::function<void()> f) override { on_close_ = std::move(f); }
  void closed_now() {
    if (closed_) return;
    closed_ = true;
    s_.reset();
    if (on_close_) std::exchange(on_close_, nullptr)();
  }

 protected:
  std::shared_ptr<SessionBase> s_;
  bool closed_ = false;

 private:
  std::function<void()> on_close_;
};

class SseStream final : public SessionHandle<Stream> {
 public:
  using SessionHandle::SessionHandle;
  void send(std::string data) override {
    if (!closed_ && s_) s_->push(std::move(data));
  }
};

class ChunkedBodyImpl final : public SessionHandle<ChunkedBody> {
 public:
  using SessionHandle::SessionHandle;
  void write(std::string data, std::function<void()> sent) override {
    if (closed_ || data.empty()) return;
    if (!s_->framed()) return s_->push_chunk(std::move(data), std::move(sent), false);
    char size[20];
    std::snprintf(size, sizeof size, "%zx\r\n", data.size());
    s_->push_chunk(size + std::move(data) + "\r\n", std::move(sent), false);
  }
  void end() override {
    if (closed_) return;
    s_->push_chunk(s_->framed() ? "0\r\n\r\n" : "", nullptr, true);
  }
  void abort() override {
    if (!closed_) s_->abort_chunked();
  }
};

/// What the access log says of the request being answered.
struct AccessLine {
  std::string method = "-", path = "-";
  bool token_presented = false;
};

// One connection. S is beast::tcp_stream (HTTP) or beast::ssl_stream<beast::tcp_stream> (HTTPS);
// socket operations and timeouts go to the lowest layer, reads and writes to S itself.
template <class S>
class Session final : public SessionBase, public std::enable_shared_from_this<Session<S>> {
 public:
  static constexpr bool kTls = !std::is_same_v<S, beast::tcp_stream>;

  template <class... A>
  Session(std::shared_ptr<Server::Impl> srv, tcp::socket s, A&... tls)
      : stream_(std::move(s), tls...), srv_(std::move(srv)) {
    boost::system::error_code ec;
    auto ep = socket().remote_endpoint(ec);
    if (!ec) remote_ = ep.address().to_string() + ":" + std::to_string(ep.port());
  }
  void start() {
    if constexpr (kTls) {
      lowest().expires_after(timeout());
      auto self = this->shared_from_this();
      stream_.async_handshake(ssl::stream_base::server, [self](beast::error_code ec) {
        if (!ec) return self->read();
        // debug: a port scan must not flood the log (and push real lines out of its queue).
        self->srv_->access->debug("{} TLS handshake failed: {}", self->remote_, ec.message());
        self->close();
      });
    } else {
      read();
    }
  }
  void close() override {
    boost::system::error_code ec;
    socket().shutdown(tcp::socket::shutdown_both, ec);
    socket().close(ec);
  }

  // After refusing a request whose body was not read (413, 431, 400): closing at once with
  // unread bytes in the receive buffer makes the kernel send a reset, which can destroy the
  // refusal before the client reads it (a client still sending its 2 MiB body gets "connection
  // reset" instead of the 413). So: FIN after the response, discard what still arrives for at
  // most kLinger, then close (a lingering close, as nginx and Apache do).
  static constexpr std::chrono::seconds kLinger{2};
  void linger_close() {
    boost::system::error_code ec;
    socket().shutdown(tcp::socket::shutdown_send, ec);
    lowest().expires_after(kLinger);
    drain();
  }
  void drain() {
    auto self = this->shared_from_this();
    lowest().async_read_some(asio::buffer(sink_), [self](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      self->drain();
    });
  }

  void reply(Response r, const std::string& route, double t0, bool keep_alive, bool head) override {
    auto res = std::make_shared<bh::response<bh::string_body>>();
    res->version(11);
    res->result(static_cast<bh::status>(r.status));
    res->set(bh::field::server, "rigd");
    res->set(bh::field::content_type, r.content_type);
    res->set(bh::field::cache_control, "no-store");
    res->set("X-Content-Type-Options", "nosniff");
    if (kTls) res->set(bh::field::strict_transport_security, "max-age=31536000");
    if (!srv_->cfg.cors_origin.empty()) res->set(bh::field::access_control_allow_origin, srv_->cfg.cors_origin);
    for (const auto& [k, v] : r.headers) res->set(k, v);
    res->keep_alive(keep_alive);
    const std::size_t n = r.body.size();
    if (!head) res->body() = std::move(r.body);
    res->content_length(n);
    ++srv_->by_status[r.status];
    auto self = this->shared_from_this();
    const int status = r.status;
    bh::async_write(stream_, *res, [self, res, route, t0, keep_alive, status, n](beast::error_code ec, std::size_t) {
      const double took = steady_now_s() - t0;
      self->srv_->latency[route].add(took);
      self->log_access(route, status, n, took);
      if (!ec && !keep_alive && self->linger_) return self->linger_close();
      if (ec || !keep_alive) return self->close();
      self->read();
    });
  }

  std::shared_ptr<Stream> open_stream(const std::string& content_type, double t0) override {
    lowest().expires_never();
    std::string h = "HTTP/1.1 200 OK\r\nServer: rigd\r\nContent-Type: " + content_type +
                    "\r\nCache-Control: no-store\r\nConnection: close\r\nX-Accel-Buffering: no\r\n";
    if (!srv_->cfg.cors_origin.empty()) h += "Access-Control-Allow-Origin: " + srv_->cfg.cors_origin + "\r\n";
    h += "\r\n";
    auto st = std::make_shared<SseStream>(this->shared_from_this());
    sse_ = st;
    is_sse_ = true;
    ++srv_->streams;
    ++srv_->by_status[200];
    log_access("stream", 200, 0, steady_now_s() - t0);
    push(std::move(h));
    watch_close();
    return st;
  }

  std::shared_ptr<ChunkedBody> open_chunked(const Response& head, double t0) override {
    std::string h = "HTTP/1.1 " + std::to_string(head.status) + " " +
                    std::string(bh::obsolete_reason(static_cast<bh::status>(head.status))) +
                    "\r\nServer: rigd\r\nContent-Type: " + head.content_type +
                    "\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n";
    if (kTls) h += "Strict-Transport-Security: max-age=31536000\r\n";
    if (!srv_->cfg.cors_origin.empty()) h += "Access-Control-Allow-Origin: " + srv_->cfg.cors_origin + "\r\n";
    for (const auto& [k, v] : head.headers) h += k + ": " + v + "\r\n";
    // HTTP/1.0 has no chunked coding: its body ends where the connection does.
    h += framed() ? "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n" : "Connection: close\r\n\r\n";
    auto body = std::make_shared<ChunkedBodyImpl>(this->shared_from_this());
    chunked_ = body;
    chunked_status_ = head.status;
    chunked_t0_ = t0;
    // The read that notices a client going away has no deadline; each chunk's write gets one
    // (write_next). Beast keeps a pending read's timer, so the read must be pending first.
    lowest().expires_never();
    watch_close();
    enqueue({std::move(h), nullptr, false});
    return body;
  }
  bool framed() const override { return !http10_; }

  // SSE writes, in order; a client more than kMaxQueued events behind is dropped.
  void push(std::string data) override {
    if (dead_) return;
    if (out_.size() > kMaxQueued) return stream_gone();
    enqueue({std::move(data), nullptr, false});
  }

  // A chunked body's producer waits for `sent`, so this queue stays short without a limit.
  void push_chunk(std::string data, std::function<void()> sent, bool last) override {
    if (dead_) return;
    chunked_bytes_ += data.size();
    enqueue({std::move(data), std::move(sent), last});
  }

  void abort_chunked() override {
    srv_->access->warn("{} {} {} chunked body aborted by rigd after {} B", remote_, line_.method, line_.path,
                       chunked_bytes_);
    chunked_aborted_ = true;
    stream_gone();
  }

  void handle(bh::request<bh::string_body> raw, double t0);

 private:
  static constexpr std::size_t kMaxQueued = 1024;

  tcp::socket& socket() { return beast::get_lowest_layer(stream_).socket(); }
  beast::tcp_stream& lowest() { return beast::get_lowest_layer(stream_); }
  std::chrono::milliseconds timeout() const {
    return std::chrono::milliseconds(static_cast<int64_t>(srv_->cfg.request_timeout_s * 1000));
  }
  void log_access(const std::string& route, int status, std::size_t bytes, double took_s) const {
    srv_->access->info("{} {} {} [{}] {} {} B {:.1f} ms {}", remote_, line_.method, line_.path, route, status, bytes,
                       took_s * 1e3, line_.token_presented ? "token" : "anonymous");
  }

  struct Out {
    std::string bytes;
    std::function<void()> sent;  // a chunk's producer cue
    bool last = false;           // the final chunk: close once written
  };
  void enqueue(Out o) {
    out_.push_back(std::move(o));
    if (!writing_) write_next();
  }
  void write_next() {
    writing_ = !out_.empty() && !dead_;
    if (!writing_) return;
    // A chunked body's client must keep reading; an event stream may be idle for long.
    if (!chunked_.expired()) lowest().expires_after(timeout() * 3);
    auto self = this->shared_from_this();
    asio::async_write(stream_, asio::buffer(out_.front().bytes), [self](beast::error_code ec, std::size_t) {
      if (ec) return self->stream_gone();
      Out done = std::move(self->out_.front());
      self->out_.pop_front();
      if (done.last) return self->chunked_done();
      if (done.sent) done.sent();  // may queue the next chunk: writing_ is still set
      self->write_next();
    });
  }
  void chunked_done() {
    const double took = steady_now_s() - chunked_t0_;
    ++srv_->by_status[chunked_status_];
    srv_->latency["chunked"].add(took);
    log_access("chunked", chunked_status_, chunked_bytes_, took);
    dead_ = true;
    writing_ = false;
    close();
    if (auto b = chunked_.lock()) b->closed_now();
  }
  // The client sends nothing on an event stream; a read completes only when it goes away.
  void watch_close() {
    auto self = this->shared_from_this();
    stream_.async_read_some(asio::buffer(sink_), [self](beast::error_code ec, std::size_t) {
      if (ec) return self->stream_gone();
      self->watch_close();
    });
  }
  void stream_gone() {
    if (dead_) return;
    if (!chunked_.expired() && !chunked_aborted_) {  // a body the client did not take to its end
      ++srv_->by_status[chunked_status_];
      srv_->access->info("{} {} {} [chunked] {} {} B {:.1f} ms: cut off (the client went away or stopped reading)",
                         remote_, line_.method, line_.path, chunked_status_, chunked_bytes_,
                         (steady_now_s() - chunked_t0_) * 1e3);
    }
    dead_ = true;
    writing_ = false;
    if (is_sse_) --srv_->streams;
    close();
    if (auto s = sse_.lock()) s->closed_now();
    if (auto b = chunked_.lock()) b->closed_now();
  }

  void read() {
    parser_.emplace();
    parser_->body_limit(srv_->cfg.body_limit);
    parser_->header_limit(static_cast<std::uint32_t>(srv_->cfg.header_limit));
    lowest().expires_after(timeout());
    line_ = AccessLine{};
    auto self = this->shared_from_this();
    bh::async_read(stream_, buf_, *parser_, [self](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

  void on_read(beast::error_code ec) {
    const double t0 = steady_now_s();
    if (ec == bh::error::end_of_stream || ec == asio::error::operation_aborted || ec == beast::error::timeout ||
        ec == asio::error::connection_reset || ec == asio::error::eof || ec == ssl::error::stream_truncated) {
      return close();
    }
    linger_ = static_cast<bool>(ec);  // refused before its body was read: see linger_close
    if (ec == bh::error::body_limit) {
      return reply(Response::error(413, "request body larger than " + std::to_string(srv_->cfg.body_limit) + " bytes"),
                   "rejected", t0, false, false);
    }
    if (ec == bh::error::header_limit) {
      return reply(
          Response::error(431, "request headers larger than " + std::to_string(srv_->cfg.header_limit) + " bytes"),
          "rejected", t0, false, false);
    }
    if (ec) return reply(Response::error(400, "malformed HTTP request: " + ec.message()), "rejected", t0, false, false);
    handle(parser_->release(), t0);
  }

  S stream_;
  beast::flat_buffer buf_;
  std::optional<bh::request_parser<bh::string_body>> parser_;
  std::shared_ptr<Server::Impl> srv_;
  std::string remote_;
  AccessLine line_;
  std::deque<Out> out_;
  bool writing_ = false;
  std::array<char, 256> sink_{};
  std::weak_ptr<SseStream> sse_;
  bool is_sse_ = false;
  std::weak_ptr<ChunkedBodyImpl> chunked_;
  int chunked_status_ = 200;
  double chunked_t0_ = 0;
  std::size_t chunked_bytes_ = 0;
  bool http10_ = false, chunked_aborted_ = false;
  bool dead_ = false;
  bool linger_ = false;  ///< the request being answered was refused unread
};

class HttpExchange final : public Exchange {
 public:
  HttpExchange(std::shared_ptr<SessionBase> s, std::string route, double t0, bool keep_alive, bool head)
      : s_(std::move(s)), route_(std::move(route)), t0_(t0), keep_alive_(keep_alive), head_(head) {}
  ~HttpExchange() override {
    // A handler that dropped its exchange without replying is a server bug; the client still
    // gets an answer.
    if (s_) s_->reply(Response::error(500, "the handler did not reply"), route_, t0_, false, head_);
  }
  void reply(Response r) override {
    if (!s_) return;
    std::exchange(s_, nullptr)->reply(std::move(r), route_, t0_, keep_alive_, head_);
  }
  std::shared_ptr<Stream> stream(const std::string& content_type) override {
    if (!s_) return nullptr;
    return std::exchange(s_, nullptr)->open_stream(content_type, t0_);
  }
  std::shared_ptr<ChunkedBody> chunked(const Response& head) override {
    if (!s_) return nullptr;
    return std::exchange(s_, nullptr)->open_chunked(head, t0_);
  }

 private:
  std::shared_ptr<SessionBase> s_;
  std::string route_;
  double t0_;
  bool keep_alive_, head_;
};

template <class S>
void Session<S>::handle(bh::request<bh::string_body> raw, double t0) {
  Request rq;
  rq.method = std::string(raw.method_string());
  rq.target = std::string(raw.target());
  rq.remote = remote_;
  for (const auto& f : raw) {
    std::string k(f.name_string());
    for (char& c : k) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    rq.headers[k] = std::string(f.value());
  }
  rq.body = std::move(raw.body());
  const bool keep = raw.keep_alive(), head = rq.method == "HEAD";
  http10_ = raw.version() < 11;
  const std::size_t qpos = rq.target.find('?');
  line_.method = rq.method;
  line_.path = rq.target.substr(0, std::min<std::size_t>(qpos, 200));  // the query may carry a ticket
  line_.token_presented = rq.headers.count("authorization") > 0;
  auto path = url_decode(std::string_view(rq.target).substr(0, qpos), false);
  auto query =
      parse_query(qpos == std::string::npos ? std::string_view() : std::string_view(rq.target).substr(qpos + 1));
  if (!path || !query || path->empty() || (*path)[0] != '/' || path->find('\0') != std::string::npos) {
    return reply(Response::error(400, "malformed request target (bad percent-encoding or not an absolute path)"),
                 "rejected", t0, keep, head);
  }
  rq.path = *path;
  rq.query = std::move(*query);
  const ServerConfig& cfg = srv_->cfg;
  if (rq.method == "OPTIONS" && !cfg.cors_origin.empty()) {
    Response r;
    r.status = 204;
    r.headers = {{"Access-Control-Allow-Methods", "GET, POST, DELETE, OPTIONS"},
                 {"Access-Control-Allow-Headers", "Authorization, Content-Type"},
                 {"Access-Control-Max-Age", "600"}};
    return reply(std::move(r), "preflight", t0, keep, head);
  }
  auto m = srv_->router.match(rq.method, rq.target.substr(0, qpos));
  if (!m.route) {
    if (m.path_known) {
      return reply(Response::error(405, "method " + rq.method + " not allowed on " + rq.path), "unmatched", t0, keep,
                   head);
    }
    if ((rq.method == "GET" || rq.method == "HEAD") && rq.path.rfind("/api/", 0) != 0) {
      if (auto r = srv_->serve_static(rq)) return reply(std::move(*r), "static", t0, keep, head);
    }
    return reply(Response::error(404, "no such resource: " + rq.path), "unmatched", t0, keep, head);
  }
  const std::string route = m.route->method + " " + m.route->pattern;
  const Access access = m.route->access;
  const bool ticketed =
      access == Access::kStream && rq.query.count("ticket") && srv_->ticket_valid(rq.query.at("ticket"));
  const bool protect = access == Access::kWrite ||
                       ((access == Access::kRead || access == Access::kStream) && cfg.protect_reads && !ticketed) ||
                       (access == Access::kMonitor && cfg.protect_monitoring);
  if (protect) {
    const std::string auth = rq.header("authorization");
    const std::string prefix = "Bearer ";
    if (auth.rfind(prefix, 0) != 0) {
      Response r = Response::error(401, access == Access::kStream
                                            ? "this stream needs 'Authorization: Bearer <token>' or a valid ?ticket= "
                                              "(POST /api/v1/events/ticket; tickets expire)"
                                            : "this route needs 'Authorization: Bearer <token>'");
      r.headers.push_back({"WWW-Authenticate", "Bearer realm=\"rigd\""});
      return reply(std::move(r), route, t0, keep, head);
    }
    if (cfg.token.empty() || !token_equal(auth.substr(prefix.size()), cfg.token)) {
      return reply(Response::error(403, cfg.token.empty() ? "no API token is configured: write routes are disabled"
                                                          : "wrong token"),
                   route, t0, keep, head);
    }
  }
  rq.params = std::move(m.params);
  auto ex = std::make_shared<HttpExchange>(this->shared_from_this(), route, t0, keep, head);
  try {
    m.route->handler(rq, ex);
  } catch (const std::exception& e) {
    ex->reply(Response::error(500, std::string("internal error: ") + e.what()));
  }
}

}  // namespace

void Server::Impl::accept() {
  auto self = shared_from_this();
  acceptor.async_accept([self](beast::error_code ec, tcp::socket s) {
    if (self->stopped) return;
    if (!ec) {
      std::erase_if(self->sessions, [](const auto& w) { return w.expired(); });
      if (self->tls) {
        auto sess = std::make_shared<Session<beast::ssl_stream<beast::tcp_stream>>>(self, std::move(s), *self->tls);
        self->sessions.push_back(sess);
        sess->start();
      } else {
        auto sess = std::make_shared<Session<beast::tcp_stream>>(self, std::move(s));
        self->sessions.push_back(sess);
        sess->start();
      }
    }
    self->accept();
  });
}

Status Server::Impl::load_tls() {
  if (cfg.tls_cert.empty()) return ok_status();
  tls.emplace(ssl::context::tls_server);
  // TLS 1.2 and later only; no compression, no session renegotiation by the client.
  tls->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 | ssl::context::no_sslv3 |
                   ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 | ssl::context::no_compression |
                   ssl::context::single_dh_use);
  SSL_CTX_set_min_proto_version(tls->native_handle(), TLS1_2_VERSION);
  boost::system::error_code ec;
  tls->use_certificate_chain_file(cfg.tls_cert.string(), ec);
  if (ec)
    return Error{Errc::kInvalidArgument,
                 "https: cannot load the certificate " + cfg.tls_cert.string() + ": " + ec.message()};
  tls->use_private_key_file(cfg.tls_key.string(), ssl::context::pem, ec);
  // OpenSSL also refuses a key that does not belong to the certificate here ("key values mismatch").
  if (ec)
    return Error{Errc::kInvalidArgument, "https: cannot load the private key " + cfg.tls_key.string() + " for " +
                                             cfg.tls_cert.string() + ": " + ec.message()};
  if (SSL_CTX_check_private_key(tls->native_handle()) != 1)
    return Error{Errc::kInvalidArgument,
                 "https: the key " + cfg.tls_key.string() + " does not match the certificate " + cfg.tls_cert.string()};
  return ok_status();
}

std::optional<Response> Server::Impl::serve_static(const Request& rq) const {
  const std::string* best = nullptr;
  const fs::path* root = nullptr;
  for (const auto& [prefix, dir] : cfg.static_roots) {
    if (rq.path.rfind(prefix, 0) == 0 && (!best || prefix.size() > best->size())) {
      best = &prefix;
      root = &dir;
    }
  }
  if (!best) return std::nullopt;
  std::string rel = rq.path.substr(best->size());
  // No "..", no hidden files, no backslashes: the path must name a file under the root.
  std::size_t i = 0;
  while (i <= rel.size()) {
    const std::size_t j = std::min(rel.find('/', i), rel.size());
    const std::string seg = rel.substr(i, j - i);
    if (!seg.empty() && (seg[0] == '.' || seg.find('\\') != std::string::npos)) {
      return Response::error(404, "no such resource: " + rq.path);
    }
    i = j + 1;
  }
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  std::error_code ec;
  const fs::path base = fs::canonical(*root, ec);
  if (ec) return Response::error(404, "no such resource: " + rq.path);
  const fs::path full = fs::canonical(base / rel, ec);
  const std::string b = base.string() + "/";
  if (ec || full.string().rfind(b, 0) != 0 || !fs::is_regular_file(full, ec)) {
    return Response::error(404, "no such resource: " + rq.path);
  }
  std::ifstream in(full, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  Response r;
  r.content_type = mime(full);
  r.body = ss.str();
  return r;
}

Server::Server(asio::io_context& io, ServerConfig cfg, Router& router)
    : impl_(std::make_shared<Impl>(io, std::move(cfg), router)) {
  if (RAND_bytes(impl_->ticket_key.data(), static_cast<int>(impl_->ticket_key.size())) != 1)
    throw std::runtime_error("http: no random bytes for the ticket key (OpenSSL RAND_bytes failed)");
}

std::string Server::mint_ticket(double ttl_s) const {
  const std::string expiry = std::to_string(static_cast<int64_t>(steady_now_s() + ttl_s));
  return expiry + "." + impl_->sign(expiry);
}

Server::~Server() {
  stop();
}

Status Server::start() {
  if (auto t = impl_->load_tls(); !t) return t;
  beast::error_code ec;
  const auto addr = asio::ip::make_address(impl_->cfg.address, ec);
  if (ec) return Error{Errc::kInvalidArgument, "http: bad listen address '" + impl_->cfg.address + "'"};
  const tcp::endpoint ep(addr, impl_->cfg.port);
  const std::string where = impl_->cfg.address + ":" + std::to_string(impl_->cfg.port);
  impl_->acceptor.open(ep.protocol(), ec);
  if (!ec) impl_->acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) impl_->acceptor.bind(ep, ec);
  if (!ec) impl_->acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return Error{Errc::kPermanent, "http: cannot listen on " + where + ": " + ec.message()};
  impl_->accept();
  return ok_status();
}

void Server::stop() {
  if (!impl_ || impl_->stopped) return;
  impl_->stopped = true;
  beast::error_code ec;
  impl_->acceptor.close(ec);
  for (auto& w : impl_->sessions) {
    if (auto s = w.lock()) s->close();
  }
}

uint16_t Server::port() const {
  beast::error_code ec;
  return impl_->acceptor.local_endpoint(ec).port();
}

std::size_t Server::open_streams() const {
  return impl_->streams;
}

std::string Server::prometheus() const {
  std::string o;
  char b[256];
  o += "# HELP rigd_http_responses_total HTTP responses by status code.\n# TYPE rigd_http_responses_total counter\n";
  for (const auto& [code, n] : impl_->by_status) {
    std::snprintf(b, sizeof b, "rigd_http_responses_total{code=\"%d\"} %llu\n", code,
                  static_cast<unsigned long long>(n));
    o += b;
  }
  o += "# HELP rigd_http_request_seconds Request latency (read to response written) by route.\n"
       "# TYPE rigd_http_request_seconds histogram\n";
  for (const auto& [route, st] : impl_->latency) {
    uint64_t cum = 0;
    for (std::size_t i = 0; i <= LatencyStats::kBuckets.size(); ++i) {
      cum += st.counts[i];
      if (i < LatencyStats::kBuckets.size())
        std::snprintf(b, sizeof b, "rigd_http_request_seconds_bucket{route=\"%s\",le=\"%g\"} %llu\n", route.c_str(),
                      LatencyStats::kBuckets[i], static_cast<unsigned long long>(cum));
      else
        std::snprintf(b, sizeof b, "rigd_http_request_seconds_bucket{route=\"%s\",le=\"+Inf\"} %llu\n", route.c_str(),
                      static_cast<unsigned long long>(cum));
      o += b;
    }
    std::snprintf(
        b, sizeof b,
        "rigd_http_request_seconds_sum{route=\"%s\"} %.6f\nrigd_http_request_seconds_count{route=\"%s\"} %llu\n",
        route.c_str(), st.sum_s, route.c_str(), static_cast<unsigned long long>(st.n));
    o += b;
  }
  std::snprintf(b, sizeof b,
                "# HELP rigd_sse_clients Open event streams.\n# TYPE rigd_sse_clients gauge\nrigd_sse_clients %zu\n",
                impl_->streams);
  o += b;
  return o;
}

}  // namespace rig::http
