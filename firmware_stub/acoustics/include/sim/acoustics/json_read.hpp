#pragma once
// Reading typed, range-checked fields from JSON config objects, with errors that name the file
// (origin) and the field path. Throws std::runtime_error; for start-up/config code only.

#include <optional>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

namespace rig::sim {

class JsonReader {
 public:
  JsonReader(const nlohmann::json& j, std::string origin, std::string path = "")
      : j_(j), origin_(std::move(origin)), path_(std::move(path)) {
    if (!j_.is_object()) fail("", "must be a JSON object");
  }

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw std::runtime_error(origin_ + ": field '" + where(field) + "' " + what);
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
      fail(k, "= " + std::to_string(d) + " is outside [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
    }
    return d;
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
nlohmann::json read_json_file(const std::string& path);

}  // namespace rig::sim
