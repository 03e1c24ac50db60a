#pragma once
// The USB seam under the Crazyradio link (crazyradio_link.hpp): one Crazyradio-class dongle,
// control transfers on EP0 and one radio packet at a time on EP1 (protocols/crazyradio.hpp).
// Two implementations behind it:
//  * LibusbDongle: a real Crazyradio PA / 2.0 through libusb-1.0 (libusb_dongle.cpp);
//  * SimulatedDongle: the dongle's firmware behaviour (its radio state, auto-retry, status byte,
//    stalls) with the air relayed to rig-sim's Crazyflie radio over UDP (simulated_dongle.cpp).
//
// Contract: open() claims the device and returns its errors (Permanent: not found, no access,
// busy). control() and transfer() complete exactly once, on the io_context's thread, never
// inside the call: Ok / the IN transfer's bytes, or Disconnected (unplugged), Timeout (no IN
// transfer within 1 s: the dongle is in continuous-carrier mode, has auto-ACK off, or hangs),
// Rejected (the dongle stalled a control request it refuses). One transfer at a time: the
// link waits for each before the next. close() is silent; operations pending then never
// complete (the link drops its own state with them). Threading: call from the io_context's thread only.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>

#include "protocols/crazyradio.hpp"
#include "rig/core/result.hpp"

namespace rig::devices {

struct DongleInfo {
  std::string description;  ///< "Crazyradio PA 0.51 (bus 1 device 7, serial E4F8...)"
  std::string serial;
  uint16_t bcd_device = 0;  ///< the firmware version, e.g. 0x0051 for 0.51
};

class RadioDongle {
 public:
  using Done = std::function<void(Status)>;
  using InDone = std::function<void(Result<std::string>)>;
  virtual ~RadioDongle() = default;
  virtual Result<DongleInfo> open() = 0;
  virtual void control(protocols::crazyradio::Setup s, Done done) = 0;
  /// Bulk OUT `packet` (1..32 bytes), then the IN transfer that answers it (status + payload).
  virtual void transfer(std::string packet, InDone done) = 0;
  virtual void close() = 0;
};

/// A USB device of interest on this machine (`rigctl ports`, `rigd --list-ports`).
struct UsbRadioDevice {
  std::string kind;  ///< "Crazyradio" or "Crazyflie USB"
  int bus = 0, address = 0;
  uint16_t vid = 0, pid = 0, bcd_device = 0;
  std::string serial;  ///< empty when the device cannot be opened to read it (permissions)
};
/// Crazyradio dongles and Crazyflies on USB, by VID/PID. Blocking (milliseconds). Empty when
/// libusb cannot start (no USB on this machine); never throws.
std::vector<UsbRadioDevice> list_usb_radio_devices();

/// The real dongle named by `uri` (index among the Crazyradios found, or serial). A dedicated
/// thread runs libusb's synchronous transfers and posts each completion to `io`: the dongle
/// protocol is strictly one OUT then one IN, so nothing is gained by integrating libusb's
/// event fds into the reactor, and a hung transfer can never stall the I/O thread.
std::unique_ptr<RadioDongle> make_libusb_dongle(boost::asio::io_context& io, const protocols::crazyradio::Uri& uri);

/// The simulated dongle: its air goes to rig-sim's Crazyflie radio at host:port.
std::unique_ptr<RadioDongle> make_simulated_dongle(boost::asio::io_context& io, const std::string& host, uint16_t port);

}  // namespace rig::devices
