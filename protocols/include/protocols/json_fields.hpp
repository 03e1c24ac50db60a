#pragma once
// Reading typed, range-checked fields from JSON files (bench configs, sweeps, scenarios, the
// simulator's config), with errors that name the file (origin) and the field path. Shared by
// rigd and the simulator as the grammar of their files, like the wire codecs beside it; the one
// header in protocols/ that needs nlohmann_json. Throws std::runtime_error: for start-up and
// validation code, not for device I/O.

#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace rig::protocols {

class JsonReader {
 public:
  JsonReader(const nlohmann::json& j, std::string origin, std::string path = "")
      : j_(j), origin_(std::move(origin)), path_(std::move(path)) {
    if (!j_.is_object()) fail("", "must be a JSON object");
  }

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw std::runtime_error(origin_ + ": field '" + where(field) + "' " + what);
  }

  /// A number as a person reads it in an error: 1e+308, 0.0001, 86400 (std::to_string printed
  /// 309 digits for the first and 0.000000 for 1e-9).
  static std::string shown(double d) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", d);
    return buf;
  }

  bool has(const std::string& k) const { return j_.contains(k) && !j_.at(k).is_null(); }

  double number(const std::string& k, double def, double lo, double hi) const {
    if (!has(k)) return def;
    return number(k, lo, hi);
  }
  double number(const std::string& k, double lo, double hi) const {
    if (!has(k)) fail(k, "is required");
    const auto& v = j_.at(k);
    if (!v.is_number()) fail(k, "must be a number");
    double d = v.get<double>();
    if (!(d >= lo && d <= hi)) {
      fail(k, "= " + shown(d) + " is outside [" + shown(lo) + ", " + shown(hi) + "]");
    }
    return d;
  }
  /// An array of strings (or numbers with `number_array`); the field must be present.
  std::vector<std::string> strings(const std::string& k) const {
    if (!has(k) || !j_.at(k).is_array()) fail(k, "must be an array of strings");
    std::vector<std::string> out;
    for (const auto& v : j_.at(k)) {
      if (!v.is_string()) fail(k, "must contain strings only");
      out.push_back(v.get<std::string>());
    }
    return out;
  }
  std::vector<double> numbers(const std::string& k, double lo, double hi) const {
    if (!has(k) || !j_.at(k).is_array()) fail(k, "must be an array of numbers");
    std::vector<double> out;
    for (const auto& v : j_.at(k)) {
      if (!v.is_number()) fail(k, "must contain numbers only");
      const double d = v.get<double>();
      if (!(d >= lo && d <= hi)) fail(k, "has " + shown(d) + " outside [" + shown(lo) + ", " + shown(hi) + "]");
      out.push_back(d);
    }
    return out;
  }
  std::string string(const std::string& k, const std::string& def) const {
    if (!has(k)) return def;
    return string(k);
  }
  std::string string(const std::string& k) const {
    if (!has(k)) fail(k, "is required");
    if (!j_.at(k).is_string()) fail(k, "must be a string");
    return j_.at(k).get<std::string>();
  }
  bool boolean(const std::string& k, bool def) const {
    if (!has(k)) return def;
    if (!j_.at(k).is_boolean()) fail(k, "must be true or false");
    return j_.at(k).get<bool>();
  }
  std::optional<JsonReader> object(const std::string& k) const {
    if (!has(k)) return std::nullopt;
    return JsonReader(j_.at(k), origin_, where(k));
  }
  /// Rejects keys that are not in `known` (catches typos in hand-written fixtures).
  void only(std::initializer_list<const char*> known) const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      bool ok = false;
      for (const char* k : known) ok = ok || it.key() == k;
      if (!ok && it.key().rfind("_", 0) != 0) fail(it.key(), "is not a known field");
    }
  }
  const nlohmann::json& raw() const { return j_; }
  const std::string& origin() const { return origin_; }
  std::string where(const std::string& field) const {
    return path_.empty() ? field : (field.empty() ? path_ : path_ + "." + field);
  }

 private:
  const nlohmann::json& j_;
  std::string origin_;
  std::string path_;
};

/// Parses a file as JSON; throws naming the file (and line/column from the parser) on failure.
inline nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(path + ": not valid JSON: " + e.what());
  }
}

}  // namespace rig::protocols
