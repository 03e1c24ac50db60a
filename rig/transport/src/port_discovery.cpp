#include "rig/transport/port_discovery.hpp"

#include <libserialport.h>

#include <cstdio>

namespace rig::transport {

std::vector<PortInfo> list_ports() {
  std::vector<PortInfo> out;
  sp_port** ports = nullptr;
  if (sp_list_ports(&ports) != SP_OK) return out;
  for (int i = 0; ports[i]; ++i) {
    sp_port* p = ports[i];
    PortInfo info;
    info.path = sp_get_port_name(p);
    if (const char* d = sp_get_port_description(p)) info.description = d;
    const auto t = sp_get_port_transport(p);
    info.transport = t == SP_TRANSPORT_USB ? "usb" : t == SP_TRANSPORT_BLUETOOTH ? "bluetooth" : "native";
    if (t == SP_TRANSPORT_USB) {
      int vid = -1, pid = -1;
      if (sp_get_port_usb_vid_pid(p, &vid, &pid) == SP_OK) {
        info.vid = vid;
        info.pid = pid;
      }
      if (const char* s = sp_get_port_usb_serial(p)) info.serial = s;
      if (const char* s = sp_get_port_usb_manufacturer(p)) info.manufacturer = s;
      if (const char* s = sp_get_port_usb_product(p)) info.product = s;
    }
    out.push_back(std::move(info));
  }
  sp_free_port_list(ports);
  return out;
}

Result<std::string> resolve_port(const PortSpec& s, const std::vector<PortInfo>& ports) {
  if (!s.path.empty()) return s.path;
  char id[64];
  std::snprintf(id, sizeof id, "%04x:%04x", s.vid < 0 ? 0 : s.vid, s.pid < 0 ? 0 : s.pid);
  std::vector<const PortInfo*> hits;
  for (const auto& p : ports) {
    if (s.vid >= 0 && p.vid != s.vid) continue;
    if (s.pid >= 0 && p.pid != s.pid) continue;
    if (!s.serial.empty() && p.serial != s.serial) continue;
    if (p.vid < 0) continue;
    hits.push_back(&p);
  }
  const std::string what = std::string("USB port ") + id + (s.serial.empty() ? "" : " serial " + s.serial);
  if (hits.size() == 1) return hits[0]->path;
  std::string seen;
  for (const auto& p : ports) {
    char v[32];
    std::snprintf(v, sizeof v, "%04x:%04x", p.vid < 0 ? 0 : p.vid, p.pid < 0 ? 0 : p.pid);
    seen += (seen.empty() ? "" : ", ") + p.path + " (" + v + (p.serial.empty() ? "" : " " + p.serial) + ")";
  }
  if (hits.empty())
    return Error{Errc::kPermanent, "no " + what + " connected; found: " + (seen.empty() ? "none" : seen)};
  return Error{Errc::kPermanent, what + " matches " + std::to_string(hits.size()) + " ports (" + seen +
                                     "): add the serial number to the bench file"};
}

}  // namespace rig::transport
