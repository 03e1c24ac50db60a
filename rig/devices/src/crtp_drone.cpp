#include "rig/devices/crtp_drone.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "rig/core/await.hpp"
#include "rig/core/time.hpp"

namespace rig::devices {
namespace crtp = protocols::crtp;
namespace port = crtp::port;
using boost::asio::awaitable;
using crtp::Packet;

namespace {
constexpr double kRequestTimeoutS = 0.3;
constexpr double kSetpointPeriodS = 0.05;  // 20 Hz: well inside the 1000 ms e-stop watchdog

std::string u16(uint16_t v) {
  return std::string{static_cast<char>(v & 0xff), static_cast<char>(v >> 8)};
}
// Variadic, not an initializer_list: GCC 12 cannot hold one in a coroutine frame.
template <class... B>
std::string bytes(B... b) {
  return std::string{static_cast<char>(b)...};
}
Packet pk(uint8_t port, uint8_t ch, std::string data) {
  return Packet{port, ch, std::move(data), true};
}
uint8_t byte_at(const Packet& p, std::size_t i) {
  return static_cast<uint8_t>(p.data[i]);
}
/// Replies on port/channel whose payload is at least `min_size` bytes and starts with `cmd`.
std::function<bool(const Packet&)> reply_to(uint8_t port, uint8_t ch, uint8_t cmd, std::size_t min_size = 1) {
  return [=](const Packet& r) {
    return r.port == port && r.channel == ch && r.data.size() >= std::max<std::size_t>(min_size, 1) &&
           byte_at(r, 0) == cmd;
  };
}
/// A log control reply (cmd, block id, errno) for block `id`.
std::function<bool(const Packet&)> log_control_reply(uint8_t cmd, uint8_t id) {
  const auto head = reply_to(port::kLog, crtp::logging::kControlChannel, cmd, 3);
  return [=](const Packet& r) { return head(r) && byte_at(r, 1) == id; };
}
}  // namespace

CrtpDrone::CrtpDrone(boost::asio::io_context& io, std::string host, uint16_t port)
    : CrtpDrone(io, std::make_unique<UdpCrtpLink>(io, host, port)) {}

CrtpDrone::CrtpDrone(boost::asio::io_context& io, std::unique_ptr<CrtpLink> link)
    : io_(io),
      link_(std::move(link)),
      requests_(io, [this](const Requests::Request& r) { return timed_out(r); }),
      setpoint_timer_(io) {}

CrtpDrone::~CrtpDrone() {
  *alive_ = false;
  close();
}

void CrtpDrone::request(Packet p, Requests::Match match, Requests::Done done, int retries) {
  Requests::Request r;
  r.label = "port " + std::to_string(p.port) + " channel " + std::to_string(p.channel);
  r.send = [this, p = std::move(p)] { link_->send(p); };
  r.timeout_s = kRequestTimeoutS;
  r.resends = retries;  // the packet or its reply may be lost
  r.match = std::move(match);
  r.done = std::move(done);
  requests_.push(std::move(r));
}

awaitable<Result<Packet>> CrtpDrone::ask(const Query& q) {
  return await_result<Packet>([this, q](Requests::Done done) { request(q.packet, q.match, std::move(done)); });
}

Error CrtpDrone::timed_out(const Requests::Request& r) {
  health_ = {HealthLevel::kDegraded, "crazyflie: no reply to " + r.label};
  return Error{Errc::kTimeout, health_.reason};
}

void CrtpDrone::on_packet(const Packet& p) {
  last_rx_s_ = steady_now_s();
  if (p.port == port::kLog && p.channel == crtp::logging::kDataChannel) return on_log_data(p);
  requests_.offer(p);
}

void CrtpDrone::on_log_data(const Packet& p) {
  const auto ld = crtp::decode_log_data(p.data);
  if (!ld) return;
  auto it = blocks_.find(ld->block);
  if (it == blocks_.end()) return;
  if (ld->timestamp_ms < last_ts_ && last_ts_ - ld->timestamp_ms > (1u << 23)) ++ts_wraps_;
  last_ts_ = ld->timestamp_ms;
  TelemetrySample s;
  s.block = ld->block;
  s.t_drone_s = (static_cast<double>(ts_wraps_) * (1u << 24) + ld->timestamp_ms) / 1000.0;
  s.host_time_s = steady_now_s();
  std::size_t off = 0;
  for (const auto& [name, type] : it->second.vars) {
    const auto v = crtp::unpack_log_value(std::string_view(ld->values).substr(std::min(off, ld->values.size())), type);
    if (!v) return;  // short packet: drop it
    s.values.emplace_back(name, *v);
    off += static_cast<std::size_t>(crtp::log_size(type));
  }
  if (it->second.sink) it->second.sink(s);
}

void CrtpDrone::connect(Done done) {
  if (!link_->is_open()) {
    auto opened = link_->open([this](const Packet& p) { on_packet(p); },
                              [this](const Error& e) {
                                health_ = {HealthLevel::kFaulted, "crazyflie: " + e.message};
                              });
    if (!opened) return done(Error{opened.error().code, "crazyflie: " + opened.error().message});
  }
  run_sequence(io_, connect_sequence(alive_), std::move(done), "crazyflie: connect");
}

// Each step returns at the first error without touching the driver: after close() or
// destruction every pending request fails Cancelled, so a dead driver is never dereferenced.
awaitable<Status> CrtpDrone::connect_sequence(std::shared_ptr<bool> alive) {
  namespace link = crtp::link;
  namespace platform = crtp::platform;
  if (!*alive) co_return Error{Errc::kCancelled, "crazyflie: closed"};
  // GCC 12 destroys temporaries in a co_await expression twice: requests are named first.
  const Query source_q{pk(port::kLink, link::kSource, bytes(link::kSourceRequest)),
                       [](const Packet& r) { return r.port == port::kLink && r.channel == link::kSource; }};
  const auto source = co_await ask(source_q);
  if (!source) co_return source.error();
  if (source->data.substr(0, link::kSourceMagic.size()) != link::kSourceMagic)
    co_return Error{Errc::kPermanent, "crazyflie: the link source is not a Crazyflie"};

  const Query version_q{
      pk(port::kPlatform, platform::kVersionChannel, bytes(platform::kGetProtocolVersion)),
      [](const Packet& r) { return r.port == port::kPlatform && r.channel == platform::kVersionChannel; }};
  const auto version = co_await ask(version_q);
  if (!version) co_return version.error();
  if (version->data.size() < 2 || byte_at(*version, 1) < platform::kMinProtocolVersion)
    co_return Error{Errc::kPermanent, "crazyflie: protocol version below 4 (no V2 TOC)"};
  protocol_version_ = byte_at(*version, 1);

  namespace L = crtp::logging;
  const Query reset_q{pk(port::kLog, L::kControlChannel, bytes(L::kReset)),
                      reply_to(port::kLog, L::kControlChannel, L::kReset)};
  const auto reset = co_await ask(reset_q);
  if (!reset) co_return reset.error();
  if (auto s = co_await fetch_toc(port::kLog, log_toc_); !s) co_return s;
  if (auto s = co_await fetch_toc(port::kParam, param_toc_); !s) co_return s;

  lifecycle_ = Lifecycle::kInactive;
  health_ = {};
  // From now on: zero-thrust setpoints and the e-stop watchdog at 20 Hz. They keep the link (and
  // its log blocks) alive, and if this process dies the drone locks within 1 s.
  spin(0.0);
  co_return ok_status();
}

awaitable<Status> CrtpDrone::fetch_toc(uint8_t port, Toc& toc) {
  namespace T = crtp::toc;
  toc.clear();
  const Query info_q{pk(port, T::kChannel, bytes(T::kGetInfoV2)), reply_to(port, T::kChannel, T::kGetInfoV2)};
  const auto info = co_await ask(info_q);
  if (!info) co_return info.error();
  if (info->data.size() < 7) co_return Error{Errc::kTransient, "crazyflie: short TOC info"};
  uint16_t n = 0;
  std::memcpy(&n, info->data.data() + 1, 2);
  for (uint16_t id = 0; id < n; ++id) {
    const auto head = reply_to(port, T::kChannel, T::kGetItemV2, 3);
    const Query item_q{pk(port, T::kChannel, bytes(T::kGetItemV2) + u16(id)), [head, id](const Packet& r) {
                         return head(r) && byte_at(r, 1) == (id & 0xff) && byte_at(r, 2) == (id >> 8);
                       }};
    const auto item = co_await ask(item_q);
    if (!item) co_return item.error();
    const auto t = crtp::decode_toc_item(item->data);
    if (!t) co_return Error{Errc::kTransient, "crazyflie: malformed TOC item " + std::to_string(id)};
    toc[t->group + "." + t->name] = *t;
  }
  co_return ok_status();
}

void CrtpDrone::set_param(const std::string& name, double value, Done done) {
  auto it = param_toc_.find(name);
  if (it == param_toc_.end()) return done(Error{Errc::kInvalidArgument, "crazyflie: no parameter '" + name + "'"});
  if (it->second.type & crtp::ptype::kReadOnly)
    return done(Error{Errc::kInvalidArgument, "crazyflie: parameter '" + name + "' is read-only"});
  std::string d = u16(it->second.id);
  crtp::pack_param_value(d, it->second.type, value);
  const std::string expect = d;
  // The firmware echoes a write unchanged: a different echo means it stored something else.
  request(
      pk(port::kParam, crtp::param::kWriteChannel, d),
      [expect](const Packet& r) {
        return r.port == port::kParam && r.channel == crtp::param::kWriteChannel &&
               r.data.substr(0, 2) == expect.substr(0, 2);
      },
      [done = std::move(done), name, expect](Result<Packet> r) {
        if (!r) return done(r.error());
        if (r->data != expect) return done(Error{Errc::kRejected, "crazyflie: writing '" + name + "' was refused"});
        done(ok_status());
      });
}

void CrtpDrone::get_param(const std::string& name, std::function<void(Result<double>)> done) {
  auto it = param_toc_.find(name);
  if (it == param_toc_.end()) return done(Error{Errc::kInvalidArgument, "crazyflie: no parameter '" + name + "'"});
  const std::string id = u16(it->second.id);
  const uint8_t type = it->second.type;
  request(
      pk(port::kParam, crtp::param::kReadChannel, id),
      [id](const Packet& r) {
        return r.port == port::kParam && r.channel == crtp::param::kReadChannel && r.data.substr(0, 2) == id;
      },
      [done = std::move(done), name, type](Result<Packet> r) {
        if (!r) return done(r.error());
        if (r->data.size() < 3 || static_cast<uint8_t>(r->data[2]) != crtp::errno_::kOk)
          return done(Error{Errc::kRejected, "crazyflie: reading '" + name + "' was refused"});
        const auto v = crtp::unpack_param_value(std::string_view(r->data).substr(3), type);
        if (!v) return done(Error{Errc::kTransient, "crazyflie: short value for '" + name + "'"});
        done(*v);
      });
}

void CrtpDrone::start_log(uint8_t id, const std::vector<std::string>& vars, int period_ms, Sink sink, Done done) {
  namespace L = crtp::logging;
  if (period_ms < L::kPeriodUnitMs || period_ms > 254 * L::kPeriodUnitMs || period_ms % L::kPeriodUnitMs) {
    return done(Error{Errc::kInvalidArgument, "crazyflie: log period must be 10..2540 ms in steps of 10"});
  }
  std::string create = bytes(L::kCreateBlockV2, id);
  Block block{{}, std::move(sink)};
  int size = 0;
  for (const auto& v : vars) {
    auto it = log_toc_.find(v);
    if (it == log_toc_.end()) return done(Error{Errc::kInvalidArgument, "crazyflie: no log variable '" + v + "'"});
    size += crtp::log_size(it->second.type);
    if (size > L::kMaxBlockBytes) {
      return done(Error{Errc::kInvalidArgument, "crazyflie: log block " + std::to_string(id) + " exceeds " +
                                                    std::to_string(L::kMaxBlockBytes) + " bytes at '" + v + "'"});
    }
    // Fetch type (low nibble) as stored (high nibble): no conversion on the drone.
    create += static_cast<char>(it->second.type | it->second.type << 4);
    create += u16(it->second.id);
    block.vars.emplace_back(v, it->second.type);
  }
  run_sequence(io_,
               start_log_sequence(alive_, id, pk(port::kLog, L::kControlChannel, create), std::move(block), period_ms),
               std::move(done), "crazyflie: start_log");
}

awaitable<Status> CrtpDrone::start_log_sequence(std::shared_ptr<bool> alive, uint8_t id, Packet create, Block block,
                                                int period_ms) {
  namespace L = crtp::logging;
  if (!*alive) co_return Error{Errc::kCancelled, "crazyflie: closed"};
  const Query create_q{std::move(create), log_control_reply(L::kCreateBlockV2, id)};
  const auto created = co_await ask(create_q);
  if (!created) co_return created.error();
  const uint8_t err = byte_at(*created, 2);
  if (err != crtp::errno_::kOk && err != crtp::errno_::kExist) {  // an existing block is ours from before
    co_return Error{Errc::kRejected, "crazyflie: creating log block " + std::to_string(id) + " failed with errno " +
                                         std::to_string(err)};
  }
  blocks_[id] = std::move(block);
  const auto period = static_cast<uint8_t>(period_ms / L::kPeriodUnitMs);
  const Query start_q{pk(port::kLog, L::kControlChannel, bytes(L::kStartBlock, id, period)),
                      log_control_reply(L::kStartBlock, id)};
  const auto started = co_await ask(start_q);
  if (!started) co_return started.error();
  if (byte_at(*started, 2) != crtp::errno_::kOk)
    co_return Error{Errc::kRejected, "crazyflie: starting log block " + std::to_string(id) + " failed"};
  co_return ok_status();
}

void CrtpDrone::stop_log(uint8_t id, Done done) {
  namespace L = crtp::logging;
  request(
      pk(port::kLog, L::kControlChannel, bytes(L::kDeleteBlock, id)),
      [id](const Packet& r) {
        return r.port == port::kLog && r.channel == L::kControlChannel && r.data.size() >= 2 &&
               byte_at(r, 0) == L::kDeleteBlock && byte_at(r, 1) == id;
      },
      [this, id, done = std::move(done)](Result<Packet> r) {
        blocks_.erase(id);
        done(r ? ok_status() : Status(r.error()));
      });
}

void CrtpDrone::spin(double thrust) {
  thrust_ = std::clamp(thrust, 0.0, 1.0);
  stops_left_ = 0;
  if (commander_released_) {  // taking the commander back: thrust-0 first, as at the start
    commander_released_ = false;
    thrust_unlocked_ = false;
  }
  if (!spinning_) {
    spinning_ = true;
    thrust_unlocked_ = false;
    setpoint_tick();
  }
}

void CrtpDrone::stop_motors() {
  thrust_ = 0;
  if (spinning_ && !commander_released_) stops_left_ = kStopSetpoints;
}

void CrtpDrone::setpoint_tick() {
  // Watchdog first: from the first one, silence longer than 1000 ms locks the drone.
  link_->send(
      pk(port::kSupervisor, crtp::supervisor::kCommandChannel, bytes(crtp::supervisor::kEmergencyStopWatchdog)));
  if (stops_left_ > 0) {
    // Each tick a stop then the hand-over: any one pair that arrives leaves the drone stopped
    // and released (UDP has no resend).
    link_->send(pk(port::kGenericSetpoint, crtp::generic::kSetpointChannel, crtp::encode_stop_setpoint()));
    link_->send(pk(port::kGenericSetpoint, crtp::generic::kMetaChannel, crtp::encode_notify_setpoint_stop()));
    if (--stops_left_ == 0) commander_released_ = true;
  } else if (!commander_released_) {
    std::string sp(crtp::commander::kRpytSize - 2, '\0');  // roll, pitch, yaw 0: level
    // Motor ratio = thrust / 65535 for a level setpoint; the firmware clamps thrust and needs one
    // thrust-0 setpoint before it accepts any other.
    const double t = thrust_unlocked_ ? std::min(crtp::commander::kMaxThrust, thrust_ * 65535) : 0.0;
    thrust_unlocked_ = true;
    sp += u16(static_cast<uint16_t>(std::lround(t)));
    link_->send(pk(port::kCommander, crtp::commander::kRpytChannel, sp));
  }
  setpoint_timer_.expires_after(seconds(kSetpointPeriodS));
  setpoint_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (!ec && *alive && spinning_) setpoint_tick();
  });
}

void CrtpDrone::estop() {
  // Both paths the firmware knows: the supervisor's and the localization service's.
  link_->send(pk(port::kSupervisor, crtp::supervisor::kCommandChannel, bytes(crtp::supervisor::kEmergencyStop)));
  link_->send(pk(port::kLocalization, crtp::localization::kGenericChannel, bytes(crtp::localization::kEmergencyStop)));
  thrust_ = 0;
}

void CrtpDrone::supervisor_state(std::function<void(Result<uint16_t>)> done) {
  namespace S = crtp::supervisor;
  request(pk(port::kSupervisor, S::kInfoChannel, bytes(S::kGetStateBitfield)),
          reply_to(port::kSupervisor, S::kInfoChannel, S::kReplyBit | S::kGetStateBitfield),
          [done = std::move(done)](Result<Packet> r) {
            if (!r) return done(r.error());
            if (r->data.size() < 3) return done(Error{Errc::kTransient, "crazyflie: short supervisor reply"});
            uint16_t bits = 0;
            std::memcpy(&bits, r->data.data() + 1, 2);
            done(bits);
          });
}

Health CrtpDrone::health() const {
  const double silent = steady_now_s() - last_rx_s_;
  if (health_.level != HealthLevel::kFaulted && !blocks_.empty() && lifecycle_ != Lifecycle::kUnconfigured &&
      silent > 0.5) {
    char b[96];
    std::snprintf(b, sizeof b, "crazyflie: link lost (no packet for %.1f s)", silent);
    return {HealthLevel::kFaulted, b};
  }
  // A radio that loses most packets still carries the setpoints (each is resent until ACKed),
  // but late: degraded, with the figure and what to do.
  if (const auto q = link_->quality(); q && health_.level == HealthLevel::kOk &&
                                       lifecycle_ != Lifecycle::kUnconfigured && q->recent >= kPoorLinkMinTransfers &&
                                       q->recent_ack_rate < kPoorLinkAckRate) {
    char b[192];
    std::snprintf(b, sizeof b,
                  "crazyflie: radio link poor: %.0f %% of the last %u packets acknowledged (move the Crazyradio "
                  "closer, or to a channel free of Wi-Fi)",
                  100 * q->recent_ack_rate, q->recent);
    return {HealthLevel::kDegraded, b};
  }
  return health_;
}

void CrtpDrone::close() {
  blocks_.clear();
  spinning_ = false;
  setpoint_timer_.cancel();
  requests_.fail_all(Error{Errc::kCancelled, "crazyflie: closed"});
  link_->close();
  lifecycle_ = Lifecycle::kUnconfigured;
}

}  // namespace rig::devices
