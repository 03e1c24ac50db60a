#pragma once
// "host:port" split at its last ':' (so "::1:1510" keeps its IPv6 host), port 1..65535.
// nullopt for anything else. Header-only, no I/O.
#include <charconv>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

namespace rig {

inline std::optional<std::pair<std::string, uint16_t>> parse_host_port(std::string_view s) {
  const auto colon = s.rfind(':');
  if (colon == std::string_view::npos || colon == 0) return std::nullopt;
  unsigned port = 0;
  const auto digits = s.substr(colon + 1);
  const auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), port);
  if (ec != std::errc{} || p != digits.data() + digits.size() || port == 0 || port > 65535) return std::nullopt;
  return std::pair{std::string(s.substr(0, colon)), static_cast<uint16_t>(port)};
}

}  // namespace rig
