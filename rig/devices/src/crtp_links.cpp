// The link factory: which CrtpLink a bench's crazyflie.link names.
#include <charconv>

#include "rig/devices/crazyradio_link.hpp"
#include "rig/devices/crtp_link.hpp"
#include "rig/devices/radio_dongle.hpp"

namespace rig::devices {
namespace {

std::optional<std::pair<std::string, uint16_t>> host_port(std::string_view s) {
  const auto colon = s.rfind(':');
  if (colon == std::string_view::npos || colon == 0) return std::nullopt;
  unsigned port = 0;
  const auto digits = s.substr(colon + 1);
  const auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), port);
  if (ec != std::errc{} || p != digits.data() + digits.size() || port == 0 || port > 65535) return std::nullopt;
  return std::pair{std::string(s.substr(0, colon)), static_cast<uint16_t>(port)};
}

}  // namespace

Result<std::unique_ptr<CrtpLink>> make_crtp_link(boost::asio::io_context& io, const std::string& uri,
                                                 const std::string& simulated_air) {
  const bool bare = uri.find("://") == std::string::npos;  // host:port, as rig-sim's READY line gives
  if (bare || uri.rfind("udp://", 0) == 0) {
    const auto hp = host_port(std::string_view(uri).substr(bare ? 0 : 6));
    if (!hp) return Error{Errc::kInvalidArgument, "crazyflie link '" + uri + "': must be udp://host:port"};
    return std::unique_ptr<CrtpLink>(std::make_unique<UdpCrtpLink>(io, hp->first, hp->second));
  }
  if (uri.rfind("radio://", 0) == 0) {
    std::string why;
    const auto u = protocols::crazyradio::parse_uri(uri, &why);
    if (!u) return Error{Errc::kInvalidArgument, "crazyflie link '" + uri + "': " + why};
    std::unique_ptr<RadioDongle> dongle;
    if (simulated_air.empty()) {
      dongle = make_libusb_dongle(io, *u);
    } else {
      const auto hp = host_port(simulated_air);
      if (!hp) return Error{Errc::kInvalidArgument, "simulated dongle '" + simulated_air + "': must be host:port"};
      dongle = make_simulated_dongle(io, hp->first, hp->second);
    }
    return std::unique_ptr<CrtpLink>(std::make_unique<CrazyradioLink>(io, *u, std::move(dongle)));
  }
  return Error{Errc::kInvalidArgument, "crazyflie link '" + uri + "': must be udp:// or radio://"};
}

}  // namespace rig::devices
