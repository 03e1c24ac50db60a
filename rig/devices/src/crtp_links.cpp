// The link factory: which CrtpLink a bench's crazyflie.link names.

#include "rig/core/host_port.hpp"
#include "rig/devices/crazyradio_link.hpp"
#include "rig/devices/crtp_link.hpp"
#include "rig/devices/radio_dongle.hpp"

namespace rig::devices {

Result<std::unique_ptr<CrtpLink>> make_crtp_link(boost::asio::io_context& io, const std::string& uri,
                                                 const std::string& simulated_air) {
  const bool bare = uri.find("://") == std::string::npos;  // host:port, as rig-sim's READY line gives
  if (bare || uri.rfind("udp://", 0) == 0) {
    const auto hp = parse_host_port(std::string_view(uri).substr(bare ? 0 : 6));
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
      const auto hp = parse_host_port(simulated_air);
      if (!hp) return Error{Errc::kInvalidArgument, "simulated dongle '" + simulated_air + "': must be host:port"};
      dongle = make_simulated_dongle(io, hp->first, hp->second);
    }
    return std::unique_ptr<CrtpLink>(std::make_unique<CrazyradioLink>(io, *u, std::move(dongle)));
  }
  return Error{Errc::kInvalidArgument, "crazyflie link '" + uri + "': must be udp:// or radio://"};
}

}  // namespace rig::devices
