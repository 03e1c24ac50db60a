// Structure-aware fuzz of rigd's REST API against its own document (protocols/openapi.json):
// random sequences of requests built from every operation the document lists, with path and
// query parameters and bodies that are sometimes valid, sometimes of the wrong type, out of
// range, percent-encoded oddly or missing, sent to a running rigd on the simulated bench (which
// runs sweeps meanwhile, since some of the requests start them). Invariants per request:
//   - rigd answers (it does not crash or hang) and answers JSON where the document says so;
//   - the status is one the document lists for that operation (a 5xx only where documented);
//   - a 2xx JSON body matches the operation's response schema ($ref, type, nullable, required,
//     properties, items, enum).
// RIG_API_FUZZ_REQUESTS sets the number of requests (default 400), RIG_API_FUZZ_SEED the seed.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <fstream>
#include <random>
#include <set>

#include "percent_encode.hpp"
#include "rigd_process.hpp"

namespace {

using json = nlohmann::json;

const json& document() {
  static const json d = [] {
    std::ifstream in(RIG_SOURCE_DIR "/protocols/openapi.json");
    return json::parse(in);
  }();
  return d;
}

const json& resolve(const json& s) {
  if (s.is_object() && s.contains("$ref")) {
    const std::string ref = s["$ref"];  // "#/components/schemas/Name"
    return resolve(document()["components"]["schemas"][ref.substr(ref.rfind('/') + 1)]);
  }
  return s;
}

// Why `v` does not match `schema`, or "" when it does (the subset of OpenAPI 3.0 the document uses).
std::string schema_mismatch(const json& v, const json& schema_in, const std::string& at) {
  const json& s = resolve(schema_in);
  if (!s.is_object()) return "";
  if (v.is_null()) return s.value("nullable", false) || !s.contains("type") ? "" : at + ": null but not nullable";
  for (const char* k : {"oneOf", "anyOf"}) {
    if (!s.contains(k)) continue;
    for (const auto& alt : s[k])
      if (schema_mismatch(v, alt, at).empty()) return "";
    return at + ": matches none of " + k;
  }
  if (s.contains("enum")) {
    bool found = false;
    for (const auto& e : s["enum"]) found = found || e == v;
    if (!found) return at + ": " + v.dump() + " is not in the enum";
  }
  const std::string type = s.value("type", "");
  if (type == "object") {
    if (!v.is_object()) return at + ": not an object";
    for (const auto& r : s.value("required", json::array()))
      if (!v.contains(r.get<std::string>())) return at + ": lacks required '" + r.get<std::string>() + "'";
    const json props = s.value("properties", json::object());  // items() of a temporary would dangle
    for (const auto& [k, sub] : props.items())
      if (v.contains(k))
        if (auto m = schema_mismatch(v[k], sub, at + "." + k); !m.empty()) return m;
  } else if (type == "array") {
    if (!v.is_array()) return at + ": not an array";
    for (std::size_t i = 0; i < v.size() && i < 50; ++i)
      if (auto m = schema_mismatch(v[i], s.value("items", json::object()), at + "[" + std::to_string(i) + "]");
          !m.empty())
        return m;
  } else if (type == "string" && !v.is_string()) {
    return at + ": not a string";
  } else if (type == "integer" && !v.is_number_integer()) {
    return at + ": not an integer";
  } else if (type == "number" && !v.is_number()) {
    return at + ": not a number";
  } else if (type == "boolean" && !v.is_boolean()) {
    return at + ": not a boolean";
  }
  return "";
}

struct Operation {
  std::string method, path;
  json op;
};

std::vector<Operation> operations() {
  std::vector<Operation> out;
  for (const auto& [path, ops] : document()["paths"].items())
    for (const auto& [method, op] : ops.items()) {
      if (path == "/api/v1/events") continue;  // a stream: it never ends (test_api covers it)
      std::string m = method;
      for (char& c : m) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      out.push_back({m, path, op});
    }
  return out;
}

class Generator {
 public:
  explicit Generator(uint64_t seed) : rng_(seed) {}

  bool chance(double p) { return std::uniform_real_distribution<>(0, 1)(rng_) < p; }
  template <class T>
  const T& pick(const std::vector<T>& v) {
    return v[std::uniform_int_distribution<std::size_t>(0, v.size() - 1)(rng_)];
  }

  // A value for a parameter or field of `schema`: usually valid, sometimes not.
  json value(const json& schema_in, int depth = 0) {
    const json& s = resolve(schema_in);
    if (chance(0.12)) return pick<json>({"x", -1, 1e300, nullptr, json::array(), json::object(), "%00", true});
    if (s.contains("enum") && chance(0.8)) return pick<json>(s["enum"].get<std::vector<json>>());
    const std::string type = s.value("type", "string");
    if (type == "integer") return pick<json>({0, 1, 2, 3, 5, 25, 1000, -3, 9007199254740993LL});
    if (type == "number") return pick<json>({0.0, 0.4, 0.56, 1.5, -2.0, 1e9});
    if (type == "boolean") return chance(0.5);
    if (type == "array") {
      json a = json::array();
      if (depth < 3)
        for (int i = 0, n = std::uniform_int_distribution<>(0, 3)(rng_); i < n; ++i)
          a.push_back(value(s.value("items", json::object()), depth + 1));
      return a;
    }
    if (type == "object") {
      json o = json::object();
      const json props = s.value("properties", json::object());
      if (depth < 3)
        for (const auto& [k, sub] : props.items())
          if (chance(0.7)) o[k] = value(sub, depth + 1);
      if (chance(0.1)) o["unexpected"] = 1;
      return o;
    }
    return pick<json>({"demo.json", "paper.json", "sim", "fuzz", "table", "carpet", "nightly-demo", "",
                       "2026-12-01T00:00:00Z", "../etc/passwd", "a b", "\xc3\xa9"});
  }

  std::string encode(const std::string& s) { return rig::test::percent_encode(s); }
  std::string text(const json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

  // The request line's target and the body for one operation.
  std::pair<std::string, json> request(const Operation& o) {
    std::string target = o.path, query;
    for (const auto& p : o.op.value("parameters", json::array())) {
      const std::string name = p.value("name", ""), in = p.value("in", "");
      const json v = value(p.value("schema", json::object()));
      if (in == "path") {
        const std::string seg = "{" + name + "}";
        const std::string text_v = chance(0.05) ? std::string("%2F") : encode(text(v));
        target.replace(target.find(seg), seg.size(), text_v.empty() ? "0" : text_v);
      } else if (in == "query" && (p.value("required", false) || chance(0.4))) {
        query += (query.empty() ? "?" : "&") + name + "=" + encode(text(v));
      }
    }
    if (chance(0.05)) query += (query.empty() ? "?" : "&") + std::string("unknown=1");
    json body;
    if (o.op.contains("requestBody")) {
      const auto& content = o.op["requestBody"].value("content", json::object());
      body = content.contains("application/json") ? value(content["application/json"].value("schema", json::object()))
                                                  : json::object();
    }
    return {target + query, body};
  }

 private:
  std::mt19937_64 rng_;
};

double env_number(const char* name, double def) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtod(v, nullptr) : def;
}

}  // namespace

TEST_CASE("random requests from the API document: documented statuses, bodies that match their schemas") {
  const auto seed = static_cast<uint64_t>(env_number("RIG_API_FUZZ_SEED", 1));
  const int n = static_cast<int>(env_number("RIG_API_FUZZ_REQUESTS", 400));
  rig::test::Rigd d({"--serve", "--db", rig::test::temp_db()});
  // Something to query: a run with points (the fuzz's own submissions are mostly refused or
  // queued behind it).
  REQUIRE(d.api("POST", "/api/v1/runs", {{"file", "demo.json"}, {"operator", "sim"}}).status == 201);
  REQUIRE(d.wait_event(
      "point", [](const json& e) { return e.value("status", "") == "done"; }, 120));
  Generator g(seed);
  const auto ops = operations();
  std::map<std::string, int> statuses;
  std::vector<std::string> violations;
  int validated = 0;  // 2xx JSON bodies checked against their schema
  for (int i = 0; i < n; ++i) {
    const Operation& o = g.pick(ops);
    auto [target, body] = g.request(o);
    const bool auth = !g.chance(0.05);
    const auto r = d.api(o.method, target, body, auth);
    const std::string what = o.method + " " + target + (body.is_null() ? "" : " " + body.dump());
    ++statuses[std::to_string(r.status)];
    if (r.status == 0) {
      violations.push_back(what + ": no answer (" + r.raw + ")");
      break;  // rigd is gone: the rest would say the same
    }
    const auto& responses = o.op["responses"];
    const std::string code = std::to_string(r.status);
    // A refusal for a missing token is documented where the operation needs one; any operation
    // may get 413/415 for a body it cannot take, any read 503 while the query queue is full
    // (docs/protocols.md).
    const bool generic = (!auth && (r.status == 401 || r.status == 403)) || r.status == 413 || r.status == 415 ||
                         (o.method == "GET" && r.status == 503);
    if (!responses.contains(code) && !generic) {
      violations.push_back(what + ": status " + code + " is not in the document (" + r.raw.substr(0, 200) + ")");
      continue;
    }
    if (r.status >= 200 && r.status < 300 && responses.contains(code)) {
      const auto& content = responses[code].value("content", json::object());
      if (content.contains("application/json")) {
        if (!r.body.is_object() && !r.body.is_array()) {
          violations.push_back(what + ": not JSON: " + r.raw.substr(0, 200));
        } else if (auto m =
                       schema_mismatch(r.body, content["application/json"].value("schema", json::object()), "body");
                   !m.empty()) {
          violations.push_back(what + ": " + m);
        } else {
          ++validated;
        }
      }
    }
  }
  std::string summary;
  for (const auto& [k, v] : statuses) summary += k + " x" + std::to_string(v) + "  ";
  INFO("seed " << seed << ", " << n << " requests; statuses: " << summary << "; " << validated
               << " bodies matched their schemas");
  for (const auto& v : violations) UNSCOPED_INFO(v);
  CHECK(violations.empty());
  CHECK(validated > n / 5);  // the schemas were checked, not skipped
  // Still alive and consistent afterwards.
  CHECK(d.api("GET", "/api/v1/status").status == 200);
}
