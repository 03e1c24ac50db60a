#pragma once
// Grbl settings as JSON files write them: {"$110": 90000, "$20": 1, …}. The grammar the bench
// file (its expected settings) and the simulator's config (the stand's EEPROM) share.
// Throws std::runtime_error naming the file and field (json_fields.hpp).

#include <cstdlib>

#include "protocols/grbl.hpp"
#include "protocols/json_fields.hpp"

namespace rig::protocols::grbl {

inline Settings settings_from_json(const JsonReader& r) {
  Settings out;
  for (auto it = r.raw().begin(); it != r.raw().end(); ++it) {
    const std::string key = it.key();
    if (key.rfind('_', 0) == 0) continue;  // a comment
    char* end = nullptr;
    const long n = key.size() > 1 && key[0] == '$' ? std::strtol(key.c_str() + 1, &end, 10) : -1;
    if (n < 0 || *end != '\0' || !is_setting(static_cast<int>(n)))
      r.fail(key, "is not a Grbl 1.1 setting (\"$<n>\", e.g. \"$110\")");
    if (!it.value().is_number() || it.value().get<double>() < 0) r.fail(key, "must be a number >= 0");
    out[static_cast<int>(n)] = it.value().get<double>();
  }
  return out;
}

}  // namespace rig::protocols::grbl
