#include "rig/http/client.hpp"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstring>

namespace rig::http {
namespace {

using Clock = std::chrono::steady_clock;

struct Conn {
  int fd = -1;
  ~Conn() {
    if (fd >= 0) ::close(fd);
  }
  std::string buf;
  // Reads more bytes; false at EOF. Throws nothing: errors come back as Error.
  Result<bool> fill(Clock::time_point deadline) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return Error{Errc::kTimeout, "no response from rigd in time"};
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left));
    if (r == 0) return Error{Errc::kTimeout, "no response from rigd in time"};
    char b[16384];
    const ssize_t n = ::read(fd, b, sizeof b);
    if (n < 0) return Error{Errc::kDisconnected, std::string("read: ") + std::strerror(errno)};
    buf.append(b, static_cast<std::size_t>(n));
    return n > 0;
  }
};

Result<int> connect_to(const Url& u) {
  addrinfo hints{}, *res = nullptr;
  hints.ai_socktype = SOCK_STREAM;
  const std::string port = std::to_string(u.port);
  if (::getaddrinfo(u.host.c_str(), port.c_str(), &hints, &res) != 0 || !res)
    return Error{Errc::kDisconnected, "cannot resolve " + u.host};
  int fd = -1;
  std::string why = "no address";
  for (addrinfo* a = res; a; a = a->ai_next) {
    fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0) break;
    why = std::strerror(errno);
    ::close(fd);
    fd = -1;
  }
  ::freeaddrinfo(res);
  if (fd < 0)
    return Error{Errc::kDisconnected, "cannot reach rigd at http://" + u.host + ":" + port + " (" + why + ")"};
  return fd;
}

Status send_all(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return Error{Errc::kDisconnected, std::string("write: ") + std::strerror(errno)};
    off += static_cast<std::size_t>(n);
  }
  return ok_status();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Status line and headers; leaves the body's first bytes in c.buf.
Result<ClientResponse> read_head(Conn& c, Clock::time_point deadline) {
  std::size_t end;
  while ((end = c.buf.find("\r\n\r\n")) == std::string::npos) {
    auto r = c.fill(deadline);
    if (!r) return r.error();
    if (!*r) return Error{Errc::kTransient, "connection closed before the response headers"};
  }
  ClientResponse res;
  const std::string head = c.buf.substr(0, end);
  c.buf.erase(0, end + 4);
  if (head.rfind("HTTP/1.", 0) != 0 || head.size() < 12) return Error{Errc::kTransient, "not an HTTP response"};
  res.status = std::atoi(head.c_str() + 9);
  std::size_t pos = head.find("\r\n");
  while (pos != std::string::npos && pos < head.size()) {
    const std::size_t next = head.find("\r\n", pos + 2);
    const std::string line = head.substr(pos + 2, next == std::string::npos ? std::string::npos : next - pos - 2);
    if (auto colon = line.find(':'); colon != std::string::npos) {
      std::string v = line.substr(colon + 1);
      while (!v.empty() && v.front() == ' ') v.erase(0, 1);
      res.headers[lower(line.substr(0, colon))] = v;
    }
    pos = next;
  }
  return res;
}

std::string build(const Url& u, const std::string& method, const std::string& target, const std::string& body,
                  const std::vector<std::string>& extra) {
  std::string r = method + " " + u.base + target + " HTTP/1.1\r\nHost: " + u.host + ":" + std::to_string(u.port) +
                  "\r\nConnection: close\r\nUser-Agent: rigctl\r\n";
  for (const auto& h : extra) r += h + "\r\n";
  if (!body.empty() || method == "POST") {
    r += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
  }
  return r + "\r\n" + body;
}

}  // namespace

std::optional<Url> parse_url(const std::string& s) {
  if (s.rfind("http://", 0) != 0) return std::nullopt;
  Url u;
  std::string rest = s.substr(7);
  const std::size_t slash = rest.find('/');
  if (slash != std::string::npos) {
    u.base = rest.substr(slash);
    while (!u.base.empty() && u.base.back() == '/') u.base.pop_back();
    rest = rest.substr(0, slash);
  }
  const std::size_t colon = rest.rfind(':');
  u.host = rest.substr(0, colon);
  if (colon != std::string::npos) {
    const int p = std::atoi(rest.c_str() + colon + 1);
    if (p <= 0 || p > 65535) return std::nullopt;
    u.port = static_cast<uint16_t>(p);
  } else {
    u.port = 80;
  }
  if (u.host.empty()) return std::nullopt;
  return u;
}

Result<ClientResponse> request(const Url& url, const std::string& method, const std::string& target,
                               const std::string& body, const std::vector<std::string>& extra, double timeout_s) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
  auto fd = connect_to(url);
  if (!fd) return fd.error();
  Conn c;
  c.fd = *fd;
  // A server may answer before reading the whole body (413) and close: read its reply anyway.
  const Status sent = send_all(c.fd, build(url, method, target, body, extra));
  auto head = read_head(c, deadline);
  if (!head) return sent ? head : Result<ClientResponse>(sent.error());
  ClientResponse res = std::move(head.value());
  if (lower(res.headers["transfer-encoding"]) == "chunked") {
    std::string out;
    for (;;) {
      std::size_t eol;
      while ((eol = c.buf.find("\r\n")) == std::string::npos) {
        auto r = c.fill(deadline);
        if (!r) return r.error();
        if (!*r) return Error{Errc::kTransient, "truncated chunked body"};
      }
      const std::size_t n = std::strtoul(c.buf.c_str(), nullptr, 16);
      while (c.buf.size() < eol + 2 + n + 2) {
        auto r = c.fill(deadline);
        if (!r) return r.error();
        if (!*r) return Error{Errc::kTransient, "truncated chunked body"};
      }
      out += c.buf.substr(eol + 2, n);
      c.buf.erase(0, eol + 2 + n + 2);
      if (n == 0) break;
    }
    res.body = std::move(out);
    return res;
  }
  const bool has_len = res.headers.count("content-length");
  const std::size_t len = has_len ? std::strtoul(res.headers["content-length"].c_str(), nullptr, 10) : 0;
  while (!has_len || c.buf.size() < len) {
    auto r = c.fill(deadline);
    if (!r) return r.error();
    if (!*r) break;
  }
  if (has_len && c.buf.size() < len) return Error{Errc::kTransient, "truncated body"};
  res.body = has_len ? c.buf.substr(0, len) : c.buf;
  return res;
}

Result<int> stream_events(const Url& url, const std::string& target, const std::vector<std::string>& extra,
                          const std::function<bool(const std::string&, const std::string&)>& on_event,
                          double idle_timeout_s) {
  auto fd = connect_to(url);
  if (!fd) return fd.error();
  Conn c;
  c.fd = *fd;
  if (auto s = send_all(c.fd, build(url, "GET", target, "", extra)); !s) return s.error();
  auto idle = [&] { return Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(idle_timeout_s * 1000)); };
  auto head = read_head(c, idle());
  if (!head) return head.error();
  if (head->status != 200) return head->status;
  std::string event, data;
  for (;;) {
    std::size_t eol;
    while ((eol = c.buf.find('\n')) == std::string::npos) {
      auto r = c.fill(idle());
      if (!r) return r.error();
      if (!*r) return 200;
    }
    std::string line = c.buf.substr(0, eol);
    c.buf.erase(0, eol + 1);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      if (!data.empty() && !on_event(event.empty() ? "message" : event, data)) return 200;
      event.clear();
      data.clear();
    } else if (line.rfind("event:", 0) == 0) {
      event = line.substr(line.size() > 6 && line[6] == ' ' ? 7 : 6);
    } else if (line.rfind("data:", 0) == 0) {
      data += (data.empty() ? "" : "\n") + line.substr(line.size() > 5 && line[5] == ' ' ? 6 : 5);
    }
  }
}

}  // namespace rig::http
