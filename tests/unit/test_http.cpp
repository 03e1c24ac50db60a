// The HTTP layer without a network: route matching and decoding, and the OpenAPI document
// (protocols/openapi.json) held against the routes rigd really registers, method by method, with
// the token requirement of each.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <fstream>
#include <set>

#include <boost/asio/io_context.hpp>
#include <nlohmann/json.hpp>

#include "rig/api/api.hpp"
#include "rig/api/csv.hpp"
#include "rig/http/router.hpp"

using rig::http::Access;
using rig::http::Router;

TEST_CASE("router: literal and captured segments, 405 versus 404, HEAD as GET") {
  Router r;
  int hit = 0;
  r.add("GET", "/api/v1/runs/{id}", Access::kRead, [&](auto&, auto) { hit = 1; });
  r.add("GET", "/api/v1/runs/{id}/export", Access::kRead, [&](auto&, auto) { hit = 2; });
  r.add("POST", "/api/v1/runs", Access::kWrite, [&](auto&, auto) { hit = 3; });
  auto m = r.match("GET", "/api/v1/runs/42");
  REQUIRE(m.route);
  CHECK(m.params.at("id") == "42");
  CHECK(r.match("GET", "/api/v1/runs/42/export").route->pattern == "/api/v1/runs/{id}/export");
  CHECK(r.match("HEAD", "/api/v1/runs/7").route);
  auto wrong = r.match("DELETE", "/api/v1/runs");
  CHECK_FALSE(wrong.route);
  CHECK(wrong.path_known);  // 405
  auto none = r.match("GET", "/api/v1/nothing");
  CHECK_FALSE(none.route);
  CHECK_FALSE(none.path_known);  // 404
  CHECK_FALSE(r.match("GET", "/api/v1/runs/42/export/more").route);
  // Segments are split before they are decoded: an encoded '/' stays in its parameter (the route
  // does not change), a decoded literal matches, a malformed escape matches nothing.
  auto slash = r.match("GET", "/api/v1/runs/..%2Fetc/export");
  REQUIRE(slash.route);
  CHECK(slash.route->pattern == "/api/v1/runs/{id}/export");
  CHECK(slash.params.at("id") == "../etc");
  CHECK(r.match("GET", "/api/v1/run%73/7").route);
  CHECK_FALSE(r.match("GET", "/api/v1/runs/%zz").route);
}

TEST_CASE("url decoding and query strings, malformed escapes refused") {
  CHECK(rig::http::url_decode("/a%20b", false) == "/a b");
  CHECK(rig::http::url_decode("a+b", true) == "a b");
  CHECK(rig::http::url_decode("a+b", false) == "a+b");
  CHECK_FALSE(rig::http::url_decode("%2", false));
  CHECK_FALSE(rig::http::url_decode("%zz", false));
  auto q = rig::http::parse_query("surface=carpet&q=demo%20run&empty=&&flag");
  REQUIRE(q);
  CHECK(q->at("surface") == "carpet");
  CHECK(q->at("q") == "demo run");
  CHECK(q->at("empty").empty());
  CHECK(q->count("flag"));
  CHECK_FALSE(rig::http::parse_query("a=%G0"));
}

TEST_CASE("the OpenAPI document lists exactly the routes rigd serves, with their token requirement") {
  nlohmann::json doc;
  std::ifstream(RIG_SOURCE_DIR "/protocols/openapi.json") >> doc;
  REQUIRE(doc["openapi"] == "3.0.3");

  // rigd's real route table: the daemon on a bench whose devices are never connected.
  char dir[] = "/tmp/rig-openapi-XXXXXX";
  REQUIRE(::mkdtemp(dir));
  const std::string db = std::string(dir) + "/o.sqlite";
  auto w = rig::storage::Writer::open(db);
  REQUIRE(w);
  auto readers = rig::storage::ReaderPool::open(db, 1);
  REQUIRE(readers);
  boost::asio::io_context io;
  auto bench = rig::sweep::load_bench(RIG_SOURCE_DIR "/fixtures/bench-sim.json");
  rig::daemon::Daemon d(io, bench, {"/dev/null", "/dev/null", "127.0.0.1:1", "udp://127.0.0.1:1", ""}, **w, nullptr);
  rig::api::ApiContext ctx(io, d, **readers);
  Router router;
  rig::api::add_api_routes(router, ctx);

  std::set<std::string> served, documented;
  for (const auto& r : router.routes()) {
    std::string m = r.method;
    for (char& c : m) c = static_cast<char>(std::tolower(c));
    const std::string key = m + " " + r.pattern;
    served.insert(key);
    INFO(key);
    REQUIRE(doc["paths"].contains(r.pattern));
    REQUIRE(doc["paths"][r.pattern].contains(m));
    const auto& op = doc["paths"][r.pattern][m];
    CHECK(op.contains("security") == (r.access == Access::kWrite));
    CHECK(op["responses"].contains("200") != op["responses"].contains("201"));
    // Path parameters in the pattern are declared.
    std::set<std::string> declared;
    for (const auto& p : op.value("parameters", nlohmann::json::array()))
      if (p["in"] == "path") declared.insert(p["name"].get<std::string>());
    for (std::size_t i = r.pattern.find('{'); i != std::string::npos; i = r.pattern.find('{', i + 1)) {
      CHECK(declared.count(r.pattern.substr(i + 1, r.pattern.find('}', i) - i - 1)));
    }
  }
  for (const auto& [path, ops] : doc["paths"].items())
    for (const auto& [m, op] : ops.items()) documented.insert(m + " " + path);
  CHECK(served == documented);
  // Every $ref resolves.
  std::function<void(const nlohmann::json&)> refs = [&](const nlohmann::json& j) {
    if (j.is_object()) {
      if (j.contains("$ref")) {
        const std::string ref = j["$ref"];
        INFO(ref);
        CHECK(doc["components"]["schemas"].contains(ref.substr(ref.rfind('/') + 1)));
      }
      for (const auto& [k, v] : j.items()) refs(v);
    } else if (j.is_array()) {
      for (const auto& v : j) refs(v);
    }
  };
  refs(doc);
}

TEST_CASE("CSV fields as RFC 4180 writes them") {
  using rig::api::csv_field;
  CHECK(csv_field("table") == "table");
  CHECK(csv_field("") == "");
  CHECK(csv_field("carpet, wool") == "\"carpet, wool\"");
  CHECK(csv_field("the \"good\" table") == "\"the \"\"good\"\" table\"");
  CHECK(csv_field("two\nlines") == "\"two\nlines\"");
  CHECK(rig::api::kCsvRecordEnd == "\r\n");
}
