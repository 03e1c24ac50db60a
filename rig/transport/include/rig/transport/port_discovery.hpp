#pragma once
// Finding real USB serial ports by identity with libserialport, so a bench file can name a port
// by VID/PID/serial number instead of a /dev/ttyACMn that changes on replug (docs/architecture.md §2).
// Pseudo-terminals are not listed (libserialport skips them); name those by path.
// Blocking (sysfs reads, milliseconds); call at start-up or from `rigctl ports`.

#include <optional>
#include <string>
#include <vector>

#include "rig/core/result.hpp"

namespace rig::transport {

struct PortInfo {
  std::string path;         ///< e.g. /dev/ttyACM0
  std::string description;  ///< libserialport's description
  std::string transport;    ///< usb, native, bluetooth
  int vid = -1, pid = -1;   ///< −1 when not USB
  std::string serial, manufacturer, product;
};

/// A bench file's port: a path, or a USB identity (any field left empty / −1 matches anything).
struct PortSpec {
  std::string path;
  int vid = -1, pid = -1;
  std::string serial;
};

std::vector<PortInfo> list_ports();
/// The device path for a spec: the path itself, or the one USB port matching the identity.
/// Errors name the spec and list what was found (Permanent: no match or ambiguous).
Result<std::string> resolve_port(const PortSpec& spec, const std::vector<PortInfo>& ports);

}  // namespace rig::transport
