#include "request.hpp"

#include <cerrno>
#include <cstdlib>

namespace rig::api {
using http::Request;
using http::Response;

int status_for(Errc e) {
  switch (e) {
    case Errc::kInvalidArgument:
      return 400;
    case Errc::kRejected:
    case Errc::kCancelled:  // stopped by a feed hold, an e-stop or an abort: a conflict, not a fault
      return 409;
    case Errc::kTimeout:
      return 504;
    case Errc::kNotFound:
      return 404;
    default:
      return 500;
  }
}

Response from_status(const Status& s) {
  if (s) return Response::json(200, {{"ok", true}});
  return Response::error(status_for(s.error().code), s.error().message);
}

nlohmann::json body_object(const Request& rq) {
  const std::string ct = rq.header("content-type");
  if (!rq.body.empty() && !ct.empty() && ct.find("application/json") == std::string::npos)
    throw ApiError(415, "the body must be JSON (Content-Type: application/json), not '" + ct + "'");
  if (rq.body.empty()) return nlohmann::json::object();
  auto j = nlohmann::json::parse(rq.body, nullptr, false);
  if (j.is_discarded()) throw ApiError(400, "the body is not valid JSON");
  if (!j.is_object()) throw ApiError(400, "the body must be a JSON object");
  return j;
}

std::string str_field(const nlohmann::json& b, const std::string& k, const std::string& def, bool required) {
  if (!b.contains(k)) {
    if (required) throw ApiError(400, "field '" + k + "' is required", k);
    return def;
  }
  if (!b[k].is_string()) throw ApiError(400, "field '" + k + "' must be a string", k);
  return b[k].get<std::string>();
}

double num_field(const nlohmann::json& b, const std::string& k, std::optional<double> def) {
  if (!b.contains(k)) {
    if (!def) throw ApiError(400, "field '" + k + "' is required", k);
    return *def;
  }
  if (!b[k].is_number()) throw ApiError(400, "field '" + k + "' must be a number", k);
  return b[k].get<double>();
}

int64_t int_param(const Request& rq, const std::string& name, int64_t min) {
  const std::string& s = rq.params.at(name);
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno != 0 || v < min)
    throw ApiError(400, "'" + name + "' must be an integer >= " + std::to_string(min), name);
  return v;
}

std::string who_of(const Request& rq, const nlohmann::json& b) {
  std::string who = str_field(b, "who", rq.header("x-operator"));
  return who.empty() ? "api" : who.substr(0, 64);
}

}  // namespace rig::api
