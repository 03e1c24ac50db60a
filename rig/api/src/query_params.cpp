#include "query_params.hpp"

#include <cerrno>
#include <cmath>
#include <regex>

namespace rig::api {

int64_t to_int(const Query& q, const std::string& key, int64_t def, int64_t lo, int64_t hi) {
  auto it = q.find(key);
  if (it == q.end()) return def;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(it->second.c_str(), &end, 10);
  if (it->second.empty() || *end != '\0' || errno != 0 || v < lo || v > hi)
    throw ApiError(400, "'" + key + "' must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]",
                   key);
  return v;
}

double to_num(const std::string& key, const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v)) throw ApiError(400, "'" + key + "' must be a number", key);
  return v;
}

void only(const Query& q, const std::set<std::string>& allowed) {
  for (const auto& [k, v] : q) {
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ApiError(400, "unknown query parameter '" + k + "' (allowed: " + list + ")", k);
    }
  }
}

nlohmann::json run_row(storage::Db& db, int64_t run) {
  auto r = storage::query_rows(
      db,
      "SELECT id, created_at, finished_at, sweep_name, bench_id, status, outcome, resumed, config_json, "
      "provenance_json, sweep_json, calibration_id FROM runs WHERE id = ?",
      {run});
  if (r.empty()) throw ApiError(404, "no run " + std::to_string(run));
  auto o = r[0];
  for (const char* k : {"config_json", "provenance_json", "sweep_json"}) {
    std::string name(k);
    o[name.substr(0, name.size() - 5)] = storage::json_or_null(o[k]);
    o.erase(k);
  }
  return o;
}

bool is_iso_date(const std::string& s) {
  static const std::regex iso(R"(^\d{4}-\d{2}-\d{2}(T\d{2}:\d{2}(:\d{2})?Z?)?$)");
  return std::regex_match(s, iso);
}

}  // namespace rig::api
