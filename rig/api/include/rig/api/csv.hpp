#pragma once
// CSV as RFC 4180 writes it: fields separated by commas, records ended by CRLF, a field that
// holds a comma, a double quote, CR or LF enclosed in double quotes with its quotes doubled.

#include <string>
#include <string_view>

namespace rig::api {

inline constexpr std::string_view kCsvRecordEnd = "\r\n";

/// `v` as one CSV field.
inline std::string csv_field(std::string_view v) {
  if (v.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(v);
  std::string o = "\"";
  for (char c : v) {
    if (c == '"') o += '"';
    o += c;
  }
  return o + '"';
}

}  // namespace rig::api
