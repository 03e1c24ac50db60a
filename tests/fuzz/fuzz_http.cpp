// An HTTP request as rigd's server takes it in: Beast's request parser with the server's header
// and body limits, then the target split and percent-decoded as the server does (path without
// '+' rule, query with it), then routed against every route of the API document
// (protocols/openapi.json) on its raw segments. Invariants: a decoded target that re-encodes
// decodes to itself; a matched route's captured parameters are non-empty decoded segments; a
// match is for the method asked.
#include <fstream>
#include <string>

#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http/parser.hpp>
#include <boost/beast/http/string_body.hpp>
#include <nlohmann/json.hpp>

#include "fuzz_support.hpp"
#include "percent_encode.hpp"
#include "rig/http/router.hpp"
#include "rig/http/server.hpp"

namespace bh = boost::beast::http;

namespace {

const rig::http::Router& api_router() {
  static const rig::http::Router r = [] {
    rig::http::Router router;
    std::ifstream in(RIG_SOURCE_DIR "/protocols/openapi.json");
    const auto doc = nlohmann::json::parse(in);
    for (const auto& [path, ops] : doc.at("paths").items())
      for (const auto& [method, op] : ops.items()) {
        std::string m = method;
        for (char& c : m) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
        router.add(m, path, rig::http::Access::kRead, nullptr);
      }
    return router;
  }();
  return r;
}

void route(const std::string& method, std::string_view target) {
  const std::size_t q = target.find('?');
  const auto path = rig::http::url_decode(target.substr(0, q), false);
  const auto query = rig::http::parse_query(q == std::string_view::npos ? std::string_view() : target.substr(q + 1));
  if (!path) return;
  FUZZ_CHECK(rig::http::url_decode(rig::test::percent_encode(*path, "/"), false) == *path);
  if (query)
    for (const auto& [k, v] : *query) FUZZ_CHECK(k.size() + v.size() <= target.size());
  const auto m = api_router().match(method, std::string(target.substr(0, q)));
  if (m.route) {
    FUZZ_CHECK(m.path_known);
    for (const auto& [name, value] : m.params) FUZZ_CHECK(!value.empty() && value.size() <= target.size());
    FUZZ_CHECK(m.route->method == method || (method == "HEAD" && m.route->method == "GET"));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const rig::http::ServerConfig cfg;  // the server's default limits
  bh::request_parser<bh::string_body> parser;
  parser.body_limit(cfg.body_limit);
  parser.header_limit(static_cast<std::uint32_t>(cfg.header_limit));
  boost::beast::error_code ec;
  std::string_view in = rig::fuzz::as_view(data, size);
  // Fed as the socket delivers it: what arrived so far, unconsumed bytes presented again with
  // the next arrival (as Beast's read loop does with its buffer).
  std::string pending;
  for (auto chunk : rig::fuzz::chunks(in)) {
    pending.append(chunk);
    while (!pending.empty() && !parser.is_done()) {
      const std::size_t used = parser.put(boost::asio::buffer(pending.data(), pending.size()), ec);
      pending.erase(0, used);
      if (ec == bh::error::need_more) {
        ec = {};
        break;
      }
      if (ec) return 0;
      if (used == 0) break;
    }
    if (parser.is_done()) break;
  }
  if (!parser.is_done() && !ec && parser.got_some()) parser.put_eof(ec);
  if (!parser.is_done()) return 0;
  const auto& req = parser.get();
  route(std::string(req.method_string()), req.target());
  return 0;
}
