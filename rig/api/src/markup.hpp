#pragma once
// Text for the markup reports (junit.cpp, html_report.cpp): XML escaping, and a JSON field or a
// number as text, with the report's own word for "missing". Pure; private to rig/api/src.

#include <cmath>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

namespace rig::api {

/// Escapes &, <, >, " and ' and drops the control characters XML 1.0 forbids (all but tab,
/// newline and carriage return); safe in element text and attribute values of XML and HTML.
inline std::string xml_escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      case '\'':
        o += "&apos;";
        break;
      default:
        if (static_cast<unsigned char>(c) >= 0x20 || c == '\t' || c == '\n' || c == '\r') o += c;
    }
  }
  return o;
}

/// j[k] as text (a string as is, anything else as JSON), `missing` when absent or null.
inline std::string field_text(const nlohmann::json& j, const char* k, const char* missing) {
  if (!j.is_object() || !j.contains(k) || j[k].is_null()) return missing;
  return j[k].is_string() ? j[k].get<std::string>() : j[k].dump();
}

/// v printed with `fmt`, `missing` when not finite.
inline std::string number_text(double v, const char* fmt, const char* missing) {
  if (!std::isfinite(v)) return missing;
  char b[48];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

}  // namespace rig::api
