#include "rig/http/router.hpp"

namespace rig::http {
namespace {

std::vector<std::string_view> segments(std::string_view p) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < p.size()) {
    if (p[i] == '/') {
      ++i;
      continue;
    }
    const std::size_t j = p.find('/', i);
    out.push_back(p.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i));
    if (j == std::string_view::npos) break;
    i = j;
  }
  return out;
}

int hex(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::optional<std::string> Request::q(const std::string& name) const {
  auto it = query.find(name);
  if (it == query.end()) return std::nullopt;
  return it->second;
}

std::string Request::header(const std::string& lower_name) const {
  auto it = headers.find(lower_name);
  return it == headers.end() ? std::string() : it->second;
}

Response Response::json(int status, const nlohmann::json& body) {
  Response r;
  r.status = status;
  r.body = body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return r;
}

Response Response::error(int status, const std::string& message, const std::string& field) {
  nlohmann::json e = {{"status", status}, {"message", message}};
  if (!field.empty()) e["field"] = field;
  return json(status, {{"error", e}});
}

void Router::add(std::string method, std::string pattern, Access access, Handler h) {
  routes_.push_back(Route{std::move(method), std::move(pattern), access, std::move(h)});
}

Router::Match Router::match(const std::string& method, const std::string& path) const {
  Match m;
  // Split first, then decode each segment: an encoded '/' (%2F) stays inside its segment.
  std::vector<std::string> ps;
  for (auto raw : segments(path)) {
    auto seg = url_decode(raw, false);
    if (!seg) return m;  // a malformed escape matches nothing
    ps.push_back(std::move(*seg));
  }
  for (const Route& r : routes_) {
    const auto rs = segments(r.pattern);
    if (rs.size() != ps.size()) continue;
    std::map<std::string, std::string> params;
    bool ok = true;
    for (std::size_t i = 0; i < rs.size() && ok; ++i) {
      if (rs[i].size() > 2 && rs[i].front() == '{' && rs[i].back() == '}') {
        params[std::string(rs[i].substr(1, rs[i].size() - 2))] = ps[i];
      } else {
        ok = rs[i] == ps[i];
      }
    }
    if (!ok) continue;
    m.path_known = true;
    if (r.method == method || (method == "HEAD" && r.method == "GET")) {
      m.route = &r;
      m.params = std::move(params);
      return m;
    }
  }
  return m;
}

std::optional<std::string> url_decode(std::string_view s, bool plus_space) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size()) return std::nullopt;
      const int a = hex(s[i + 1]), b = hex(s[i + 2]);
      if (a < 0 || b < 0) return std::nullopt;
      out += static_cast<char>(a * 16 + b);
      i += 2;
    } else if (plus_space && s[i] == '+') {
      out += ' ';
    } else {
      out += s[i];
    }
  }
  return out;
}

std::optional<std::map<std::string, std::string>> parse_query(std::string_view q) {
  std::map<std::string, std::string> out;
  while (!q.empty()) {
    const std::size_t amp = q.find('&');
    const std::string_view kv = q.substr(0, amp);
    q = amp == std::string_view::npos ? std::string_view() : q.substr(amp + 1);
    if (kv.empty()) continue;
    const std::size_t eq = kv.find('=');
    auto k = url_decode(kv.substr(0, eq), true);
    auto v = url_decode(eq == std::string_view::npos ? std::string_view() : kv.substr(eq + 1), true);
    if (!k || !v) return std::nullopt;
    out[*k] = *v;
  }
  return out;
}

}  // namespace rig::http
