#include "rig/http/client.hpp"

#include <curl/curl.h>

#include <cctype>
#include <cstdlib>
#include <memory>
#include <mutex>

#include "rig/version.hpp"

namespace rig::http {
namespace {

void global_init() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

struct Headers {
  curl_slist* list = nullptr;
  ~Headers() { curl_slist_free_all(list); }
  void add(const std::string& h) { list = curl_slist_append(list, h.c_str()); }
};

using Handle = std::unique_ptr<CURL, decltype(&curl_easy_cleanup)>;

// Response headers; a new status line (after a 100 Continue, say) starts them over.
size_t on_header(char* p, size_t size, size_t n, void* user) {
  auto& h = *static_cast<std::map<std::string, std::string>*>(user);
  std::string line(p, size * n);
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
  if (line.rfind("HTTP/", 0) == 0) h.clear();
  if (auto colon = line.find(':'); colon != std::string::npos) {
    std::string v = line.substr(colon + 1);
    while (!v.empty() && v.front() == ' ') v.erase(0, 1);
    h[lower(line.substr(0, colon))] = v;
  }
  return size * n;
}

size_t on_body(char* p, size_t size, size_t n, void* user) {
  static_cast<std::string*>(user)->append(p, size * n);
  return size * n;
}

/// A handle for url+target with the common options; `errbuf` receives curl's detail.
Handle open(const Url& u, const std::string& target, Headers& h, const std::vector<std::string>& extra, char* errbuf) {
  global_init();
  Handle c(curl_easy_init(), &curl_easy_cleanup);
  const std::string full = u.origin() + u.base + target;
  curl_easy_setopt(c.get(), CURLOPT_URL, full.c_str());
  curl_easy_setopt(c.get(), CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(c.get(), CURLOPT_ERRORBUFFER, errbuf);
  curl_easy_setopt(c.get(), CURLOPT_USERAGENT, (std::string("rigctl/") + kVersion).c_str());
  curl_easy_setopt(c.get(), CURLOPT_PROTOCOLS_STR, "http,https");
  // A rigd on this machine is never behind a proxy, whatever http_proxy says.
  if (loopback(u.host)) curl_easy_setopt(c.get(), CURLOPT_PROXY, "");
  if (!u.ca_file.empty()) curl_easy_setopt(c.get(), CURLOPT_CAINFO, u.ca_file.c_str());
  curl_easy_setopt(c.get(), CURLOPT_SSLVERSION, static_cast<long>(CURL_SSLVERSION_TLSv1_2));
  for (const auto& e : extra) h.add(e);
  h.add("Expect:");  // no 100-continue round trip for a JSON body
  curl_easy_setopt(c.get(), CURLOPT_HTTPHEADER, h.list);
  return c;
}

Error curl_error(CURLcode rc, const Url& u, const char* errbuf) {
  const std::string detail = errbuf[0] ? errbuf : curl_easy_strerror(rc);
  switch (rc) {
    case CURLE_COULDNT_RESOLVE_HOST:
    case CURLE_COULDNT_RESOLVE_PROXY:
    case CURLE_COULDNT_CONNECT:
      return Error{Errc::kDisconnected, "cannot reach rigd at " + u.origin() + " (" + detail + ")"};
    case CURLE_OPERATION_TIMEDOUT:
      return Error{Errc::kTimeout, "no response from rigd at " + u.origin() + " in time (" + detail + ")"};
    case CURLE_PEER_FAILED_VERIFICATION:
    case CURLE_SSL_CONNECT_ERROR:
    case CURLE_SSL_CACERT_BADFILE:
    case CURLE_SSL_CERTPROBLEM:
      return Error{Errc::kPermanent, "TLS with rigd at " + u.origin() + " failed: " + detail +
                                         (u.ca_file.empty() ? " (give its CA with --cacert FILE)" : "")};
    default:
      return Error{Errc::kTransient, "HTTP exchange with rigd at " + u.origin() + " failed: " + detail};
  }
}

}  // namespace

std::string Url::origin() const {
  const bool v6 = host.find(':') != std::string::npos;
  return scheme + "://" + (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

std::optional<Url> parse_url(const std::string& s) {
  Url u;
  std::string rest;
  if (s.rfind("http://", 0) == 0) {
    rest = s.substr(7);
  } else if (s.rfind("https://", 0) == 0) {
    u.scheme = "https";
    rest = s.substr(8);
  } else {
    return std::nullopt;
  }
  const std::size_t slash = rest.find('/');
  if (slash != std::string::npos) {
    u.base = rest.substr(slash);
    while (!u.base.empty() && u.base.back() == '/') u.base.pop_back();
    rest = rest.substr(0, slash);
  }
  std::string port;
  if (!rest.empty() && rest[0] == '[') {  // [v6]:port
    const std::size_t close = rest.find(']');
    if (close == std::string::npos) return std::nullopt;
    u.host = rest.substr(1, close - 1);
    if (close + 1 < rest.size()) {
      if (rest[close + 1] != ':') return std::nullopt;
      port = rest.substr(close + 2);
    }
  } else {
    const std::size_t colon = rest.rfind(':');
    u.host = rest.substr(0, colon);
    if (colon != std::string::npos) port = rest.substr(colon + 1);
    if (u.host.find(':') != std::string::npos) return std::nullopt;  // a bare v6 needs brackets
  }
  if (u.host.empty()) return std::nullopt;
  if (port.empty()) {
    u.port = u.scheme == "https" ? 443 : 80;
  } else {
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (*end || p <= 0 || p > 65535) return std::nullopt;
    u.port = static_cast<uint16_t>(p);
  }
  return u;
}

Result<ClientResponse> request(const Url& url, const std::string& method, const std::string& target,
                               const std::string& body, const std::vector<std::string>& extra, double timeout_s) {
  char errbuf[CURL_ERROR_SIZE] = {0};
  Headers h;
  std::vector<std::string> hs = extra;
  if (!body.empty() || method == "POST") hs.push_back("Content-Type: application/json");
  Handle c = open(url, target, h, hs, errbuf);
  ClientResponse res;
  if (method == "HEAD") {
    curl_easy_setopt(c.get(), CURLOPT_NOBODY, 1L);
  } else if (method != "GET") {
    curl_easy_setopt(c.get(), CURLOPT_CUSTOMREQUEST, method.c_str());
  }
  if (!body.empty() || method == "POST") {
    curl_easy_setopt(c.get(), CURLOPT_POSTFIELDS, body.data());
    curl_easy_setopt(c.get(), CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(body.size()));
  }
  curl_easy_setopt(c.get(), CURLOPT_TIMEOUT_MS, static_cast<long>(timeout_s * 1000));
  curl_easy_setopt(c.get(), CURLOPT_HEADERFUNCTION, on_header);
  curl_easy_setopt(c.get(), CURLOPT_HEADERDATA, &res.headers);
  curl_easy_setopt(c.get(), CURLOPT_WRITEFUNCTION, on_body);
  curl_easy_setopt(c.get(), CURLOPT_WRITEDATA, &res.body);
  const CURLcode rc = curl_easy_perform(c.get());
  long status = 0;
  curl_easy_getinfo(c.get(), CURLINFO_RESPONSE_CODE, &status);
  // A server may answer an error before reading the whole body (413) and close: that reply still
  // counts. A success cut short does not.
  if (rc != CURLE_OK && !(status >= 400 && (rc == CURLE_SEND_ERROR || rc == CURLE_RECV_ERROR)))
    return curl_error(rc, url, errbuf);
  res.status = static_cast<int>(status);
  return res;
}

namespace {

struct Download {
  const std::function<bool(std::string_view)>* on_body = nullptr;
  CURL* curl = nullptr;
  ClientResponse* res = nullptr;
  bool stopped = false;
  static size_t on_data(char* p, size_t size, size_t n, void* user) {
    auto& d = *static_cast<Download*>(user);
    if (!d.res->status) {
      long st = 0;
      curl_easy_getinfo(d.curl, CURLINFO_RESPONSE_CODE, &st);
      d.res->status = static_cast<int>(st);
    }
    if (d.res->status != 200) {
      d.res->body.append(p, size * n);
      return size * n;
    }
    if (!(*d.on_body)(std::string_view(p, size * n))) {
      d.stopped = true;
      return 0;
    }
    return size * n;
  }
};

}  // namespace

Result<ClientResponse> download(const Url& url, const std::string& target, const std::vector<std::string>& extra,
                                const std::function<bool(std::string_view)>& on_body, double idle_timeout_s) {
  char errbuf[CURL_ERROR_SIZE] = {0};
  Headers h;
  Handle c = open(url, target, h, extra, errbuf);
  ClientResponse res;
  Download d;
  d.on_body = &on_body;
  d.curl = c.get();
  d.res = &res;
  curl_easy_setopt(c.get(), CURLOPT_LOW_SPEED_LIMIT, 1L);
  curl_easy_setopt(c.get(), CURLOPT_LOW_SPEED_TIME, std::max(1L, static_cast<long>(idle_timeout_s)));
  curl_easy_setopt(c.get(), CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(idle_timeout_s * 1000));
  curl_easy_setopt(c.get(), CURLOPT_HEADERFUNCTION, on_header);
  curl_easy_setopt(c.get(), CURLOPT_HEADERDATA, &res.headers);
  curl_easy_setopt(c.get(), CURLOPT_WRITEFUNCTION, Download::on_data);
  curl_easy_setopt(c.get(), CURLOPT_WRITEDATA, &d);
  const CURLcode rc = curl_easy_perform(c.get());
  if (!res.status) {  // an empty body: the write callback never ran
    long st = 0;
    curl_easy_getinfo(c.get(), CURLINFO_RESPONSE_CODE, &st);
    res.status = static_cast<int>(st);
  }
  if (d.stopped) return res;
  if (rc == CURLE_PARTIAL_FILE || (rc == CURLE_RECV_ERROR && res.status == 200))
    return Error{Errc::kTransient, "the body from " + url.origin() + " was cut short (" +
                                       std::string(errbuf[0] ? errbuf : curl_easy_strerror(rc)) + ")"};
  if (rc != CURLE_OK) return curl_error(rc, url, errbuf);
  return res;
}

namespace {

// Splits the stream into SSE events and hands each to the callback; false stops the transfer.
struct SseReader {
  const std::function<bool(const std::string&, const std::string&)>* on_event = nullptr;
  CURL* curl = nullptr;
  std::string buf, event, data, error_body;
  bool stopped = false;
  long status = 0;

  bool line(std::string l) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    if (l.empty()) {
      const bool go_on = data.empty() || (*on_event)(event.empty() ? "message" : event, data);
      event.clear();
      data.clear();
      return go_on;
    }
    if (l.rfind("event:", 0) == 0) event = l.substr(l.size() > 6 && l[6] == ' ' ? 7 : 6);
    if (l.rfind("data:", 0) == 0) data += (data.empty() ? "" : "\n") + l.substr(l.size() > 5 && l[5] == ' ' ? 6 : 5);
    return true;
  }
  static size_t on_data(char* p, size_t size, size_t n, void* user) {
    auto& r = *static_cast<SseReader*>(user);
    if (!r.status) curl_easy_getinfo(r.curl, CURLINFO_RESPONSE_CODE, &r.status);
    if (r.status != 200) {
      r.error_body.append(p, size * n);
      return size * n;
    }
    r.buf.append(p, size * n);
    std::size_t eol;
    while ((eol = r.buf.find('\n')) != std::string::npos) {
      std::string l = r.buf.substr(0, eol);
      r.buf.erase(0, eol + 1);
      if (!r.line(std::move(l))) {
        r.stopped = true;
        return 0;  // curl ends the transfer (CURLE_WRITE_ERROR), which is what was asked
      }
    }
    return size * n;
  }
};

}  // namespace

Result<int> stream_events(const Url& url, const std::string& target, const std::vector<std::string>& extra,
                          const std::function<bool(const std::string&, const std::string&)>& on_event,
                          double idle_timeout_s) {
  char errbuf[CURL_ERROR_SIZE] = {0};
  Headers h;
  std::vector<std::string> hs = extra;
  hs.push_back("Accept: text/event-stream");
  Handle c = open(url, target, h, hs, errbuf);
  SseReader r;
  r.on_event = &on_event;
  r.curl = c.get();
  // Idle: less than one byte a second for idle_timeout_s (rigd sends a heartbeat comment).
  curl_easy_setopt(c.get(), CURLOPT_LOW_SPEED_LIMIT, 1L);
  curl_easy_setopt(c.get(), CURLOPT_LOW_SPEED_TIME, std::max(1L, static_cast<long>(idle_timeout_s)));
  curl_easy_setopt(c.get(), CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(idle_timeout_s * 1000));
  curl_easy_setopt(c.get(), CURLOPT_WRITEFUNCTION, SseReader::on_data);
  curl_easy_setopt(c.get(), CURLOPT_WRITEDATA, &r);
  const CURLcode rc = curl_easy_perform(c.get());
  if (r.stopped) return 200;
  long status = 0;
  curl_easy_getinfo(c.get(), CURLINFO_RESPONSE_CODE, &status);
  if (rc != CURLE_OK && !(status > 0 && rc == CURLE_RECV_ERROR)) return curl_error(rc, url, errbuf);
  return static_cast<int>(status);
}

}  // namespace rig::http
