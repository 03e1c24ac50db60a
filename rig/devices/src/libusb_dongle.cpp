// The real Crazyradio through libusb-1.0: discovery by VID/PID (and serial), and a USB thread
// that runs each synchronous transfer and posts its completion to the io_context
// (radio_dongle.hpp says why a thread). No hardware is needed to build or test the rest: the
// simulated dongle stands behind the same seam.
#include <libusb.h>

#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include <boost/asio/post.hpp>

#include "rig/devices/radio_dongle.hpp"
#include "rig/log/log.hpp"

namespace rig::devices {
namespace cr = protocols::crazyradio;
namespace {

constexpr unsigned kTimeoutMs = 1000;  // as cflib: a transfer not answered in 1 s is a hung dongle

Error usb_error(int rc, const std::string& what) {
  const std::string m = what + ": " + libusb_strerror(static_cast<libusb_error>(rc));
  switch (rc) {
    case LIBUSB_ERROR_NO_DEVICE:
      return {Errc::kDisconnected, m + " (unplugged?)"};
    case LIBUSB_ERROR_TIMEOUT:
      return {Errc::kTimeout, m};
    case LIBUSB_ERROR_PIPE:
      return {Errc::kRejected, m + " (the dongle stalled the request)"};
    case LIBUSB_ERROR_ACCESS:
      return {Errc::kPermanent, m + " (no permission: install the udev rules, see README \"Real bench\")"};
    case LIBUSB_ERROR_BUSY:
      return {Errc::kPermanent, m + " (another program has the dongle)"};
    default:
      return {Errc::kTransient, m};
  }
}

std::string serial_of(libusb_device_handle* h, const libusb_device_descriptor& d) {
  unsigned char buf[128] = {};
  if (d.iSerialNumber == 0) return "";
  const int n = libusb_get_string_descriptor_ascii(h, d.iSerialNumber, buf, sizeof buf);
  return n > 0 ? std::string(reinterpret_cast<char*>(buf), static_cast<std::size_t>(n)) : "";
}

struct Context {
  libusb_context* ctx = nullptr;
  Context() {
    if (libusb_init(&ctx) != 0) ctx = nullptr;
  }
  ~Context() {
    if (ctx) libusb_exit(ctx);
  }
};

class LibusbDongle final : public RadioDongle {
 public:
  LibusbDongle(boost::asio::io_context& io, cr::Uri uri) : io_(io), uri_(std::move(uri)) {}
  ~LibusbDongle() override { close(); }

  Result<DongleInfo> open() override {
    if (!usb_.ctx) return Error{Errc::kPermanent, "libusb cannot start (no USB on this machine?)"};
    auto found = find();
    if (!found) return found.error();
    if (int rc = libusb_set_configuration(handle_, cr::kConfiguration); rc != 0 && rc != LIBUSB_ERROR_BUSY)
      return release(usb_error(rc, "set configuration"));
    if (int rc = libusb_claim_interface(handle_, cr::kInterface); rc != 0)
      return release(usb_error(rc, "claim interface"));
    stop_ = false;
    worker_ = std::thread([this] { run(); });
    return found;
  }

  void control(cr::Setup s, Done done) override {
    submit([this, s = std::move(s), done = std::move(done)]() mutable {
      auto* data = reinterpret_cast<unsigned char*>(s.data.data());
      const int rc = libusb_control_transfer(handle_, s.request_type, s.request, s.value, s.index, data,
                                             static_cast<uint16_t>(s.data.size()), kTimeoutMs);
      Status st = rc < 0 ? Status(usb_error(rc, "control request 0x" + hex(s.request))) : ok_status();
      post([done = std::move(done), st = std::move(st)] { done(st); });
    });
  }

  void transfer(std::string packet, InDone done) override {
    submit([this, packet = std::move(packet), done = std::move(done)]() mutable {
      auto r = bulk(packet);
      post([done = std::move(done), r = std::move(r)] { done(r); });
    });
  }

  void close() override {
    {
      std::lock_guard lk(mu_);
      stop_ = true;
      jobs_.clear();
    }
    cv_.notify_all();
    if (worker_.joinable()) worker_.join();
    *alive_ = false;
    alive_ = std::make_shared<bool>(true);
    if (handle_) {
      libusb_release_interface(handle_, cr::kInterface);
      libusb_close(handle_);
      handle_ = nullptr;
    }
  }

 private:
  static std::string hex(uint8_t v) {
    static constexpr char d[] = "0123456789abcdef";
    return {d[v >> 4], d[v & 15]};
  }

  Result<DongleInfo> find() {
    libusb_device** list = nullptr;
    const ssize_t n = libusb_get_device_list(usb_.ctx, &list);
    int index = 0;
    std::string seen;
    Result<DongleInfo> out = Error{Errc::kPermanent, ""};
    for (ssize_t i = 0; i < n && !handle_; ++i) {
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(list[i], &d) != 0 || d.idVendor != cr::kDongleVid ||
          d.idProduct != cr::kDonglePid)
        continue;
      libusb_device_handle* h = nullptr;
      if (int rc = libusb_open(list[i], &h); rc != 0) {
        out = usb_error(rc, "open Crazyradio");
        continue;
      }
      const std::string serial = serial_of(h, d);
      seen += (seen.empty() ? "" : ", ") + (serial.empty() ? "?" : serial);
      const bool match = uri_.serial.empty() ? index++ == uri_.index : serial == uri_.serial;
      if (!match) {
        libusb_close(h);
        continue;
      }
      handle_ = h;
      char desc[160];
      std::snprintf(desc, sizeof desc, "Crazyradio %x.%02x (bus %d device %d, serial %s)", d.bcdDevice >> 8,
                    d.bcdDevice & 0xFF, libusb_get_bus_number(list[i]), libusb_get_device_address(list[i]),
                    serial.c_str());
      out = DongleInfo{desc, serial, d.bcdDevice};
    }
    libusb_free_device_list(list, 1);
    if (!handle_ && out.error().message.empty()) {
      const std::string which =
          uri_.serial.empty() ? "number " + std::to_string(uri_.index) : "with serial " + uri_.serial;
      out = Error{Errc::kPermanent, seen.empty() ? "no Crazyradio (1915:7777) is plugged in"
                                                 : "no Crazyradio " + which + "; found serials " + seen};
    }
    return out;
  }

  Error release(Error e) {
    libusb_close(handle_);
    handle_ = nullptr;
    return e;
  }

  Result<std::string> bulk(std::string packet) {
    int n = 0;
    if (packet.size() > cr::kMaxPacket) packet.resize(cr::kMaxPacket);
    auto* out = reinterpret_cast<unsigned char*>(packet.data());
    if (int rc = libusb_bulk_transfer(handle_, cr::kEndpointOut, out, static_cast<int>(packet.size()), &n, kTimeoutMs);
        rc != 0)
      return usb_error(rc, "radio packet out");
    unsigned char in[cr::kInTransferSize];
    if (int rc = libusb_bulk_transfer(handle_, cr::kEndpointIn, in, sizeof in, &n, kTimeoutMs); rc != 0)
      return usb_error(rc, "radio ACK in");
    return std::string(reinterpret_cast<char*>(in), static_cast<std::size_t>(n));
  }

  void submit(std::function<void()> job) {
    {
      std::lock_guard lk(mu_);
      if (stop_) return;
      jobs_.push_back(std::move(job));
    }
    cv_.notify_one();
  }

  template <class F>
  void post(F f) {
    boost::asio::post(io_, [alive = alive_, f = std::move(f)]() mutable {
      if (*alive) f();
    });
  }

  void run() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock lk(mu_);
        cv_.wait(lk, [this] { return stop_ || !jobs_.empty(); });
        if (stop_) return;
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      job();
    }
  }

  boost::asio::io_context& io_;
  cr::Uri uri_;
  Context usb_;
  libusb_device_handle* handle_ = nullptr;
  std::thread worker_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;  // the one queue between the I/O and USB threads
  bool stop_ = true;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace

std::vector<UsbRadioDevice> list_usb_radio_devices() {
  std::vector<UsbRadioDevice> out;
  Context usb;
  if (!usb.ctx) return out;
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(usb.ctx, &list);
  for (ssize_t i = 0; i < n; ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(list[i], &d) != 0) continue;
    const bool radio = d.idVendor == cr::kDongleVid && d.idProduct == cr::kDonglePid;
    const bool cf = d.idVendor == cr::kCrazyflieVid && d.idProduct == cr::kCrazyfliePid;
    if (!radio && !cf) continue;
    UsbRadioDevice u{radio ? "Crazyradio" : "Crazyflie USB",
                     libusb_get_bus_number(list[i]),
                     libusb_get_device_address(list[i]),
                     d.idVendor,
                     d.idProduct,
                     d.bcdDevice,
                     ""};
    libusb_device_handle* h = nullptr;
    if (libusb_open(list[i], &h) == 0) {
      u.serial = serial_of(h, d);
      libusb_close(h);
    }
    out.push_back(std::move(u));
  }
  if (n >= 0) libusb_free_device_list(list, 1);
  return out;
}

std::unique_ptr<RadioDongle> make_libusb_dongle(boost::asio::io_context& io, const cr::Uri& uri) {
  return std::make_unique<LibusbDongle>(io, uri);
}

}  // namespace rig::devices
