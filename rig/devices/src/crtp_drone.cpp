#include "rig/devices/drone.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "rig/core/time.hpp"

namespace rig::devices {
namespace crtp = protocols::crtp;
using boost::asio::ip::udp;
using crtp::Packet;

namespace {
constexpr double kRequestTimeoutS = 0.3;
std::string u16(uint16_t v) {
  return std::string{static_cast<char>(v & 0xff), static_cast<char>(v >> 8)};
}
Packet pk(uint8_t port, uint8_t ch, std::string data) {
  return Packet{port, ch, std::move(data), true};
}
}  // namespace

CrtpDrone::CrtpDrone(boost::asio::io_context& io, std::string host, uint16_t port)
    : io_(io), sock_(io), timeout_(io), setpoint_timer_(io) {
  peer_ = udp::endpoint(boost::asio::ip::make_address(host), port);
}

CrtpDrone::~CrtpDrone() {
  *alive_ = false;
  close();
}

void CrtpDrone::send_raw(const Packet& p) {
  auto b = std::make_shared<std::string>(p.bytes());
  sock_.async_send(boost::asio::buffer(*b), [b](boost::system::error_code, std::size_t) {});
}

void CrtpDrone::receive() {
  sock_.async_receive(boost::asio::buffer(buf_), [this, alive = alive_](boost::system::error_code ec, std::size_t n) {
    if (!*alive || ec == boost::asio::error::operation_aborted) return;
    if (ec == boost::asio::error::connection_refused) {
      health_ = {HealthLevel::kFaulted,
                 "crazyflie: nothing listens at " + peer_.address().to_string() + ":" + std::to_string(peer_.port())};
    } else if (!ec) {
      last_rx_s_ = steady_now_s();
      if (auto p = crtp::parse(std::string_view(buf_.data(), n))) on_packet(*p);
    }
    receive();
  });
}

void CrtpDrone::request(Packet p, std::function<bool(const Packet&)> match, std::function<void(Result<Packet>)> done,
                        int retries) {
  queue_.push_back({std::move(p), std::move(match), std::move(done), retries});
  send_next();
}

void CrtpDrone::send_next() {
  if (in_flight_ || queue_.empty()) return;
  in_flight_ = true;
  send_raw(queue_.front().request);
  timeout_.expires_after(seconds(kRequestTimeoutS));
  timeout_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (ec || !*alive || !in_flight_) return;
    in_flight_ = false;
    if (queue_.front().retries-- > 0) return send_next();  // UDP: the datagram or its reply was lost
    auto p = std::move(queue_.front());
    queue_.pop_front();
    health_ = {HealthLevel::kDegraded, "crazyflie: no reply to port " + std::to_string(p.request.port) + " channel " +
                                           std::to_string(p.request.channel)};
    p.done(Error{Errc::kTimeout, health_.reason});
    send_next();
  });
}

void CrtpDrone::on_packet(const Packet& p) {
  if (p.port == crtp::port::kLog && p.channel == 2) {  // log data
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
    for (const auto& [name, type] : it->second.first) {
      const auto v =
          crtp::unpack_log_value(std::string_view(ld->values).substr(std::min(off, ld->values.size())), type);
      if (!v) return;  // short packet: drop it
      s.values.emplace_back(name, *v);
      off += static_cast<std::size_t>(crtp::log_size(type));
    }
    if (it->second.second) it->second.second(s);
    return;
  }
  if (!in_flight_ || queue_.empty() || !queue_.front().match(p)) return;
  timeout_.cancel();
  in_flight_ = false;
  auto done = std::move(queue_.front().done);
  queue_.pop_front();
  done(p);
  send_next();
}

void CrtpDrone::connect(Done done) {
  boost::system::error_code ec;
  if (!sock_.is_open()) {
    sock_.open(udp::v4(), ec);
    if (!ec) sock_.connect(peer_, ec);
    if (ec) return done(Error{Errc::kPermanent, "crazyflie: UDP socket: " + ec.message()});
    receive();
  }
  auto shared = std::make_shared<Done>(std::move(done));
  request(
      pk(15, 1, std::string(1, '\0')), [](const Packet& r) { return r.port == 15 && r.channel == 1; },
      [this, shared](Result<Packet> r) {
        if (!r) return (*shared)(r.error());
        if (r->data.substr(0, 18) != "Bitcraze Crazyflie") {
          return (*shared)(Error{Errc::kPermanent, "crazyflie: the link source is not a Crazyflie"});
        }
        request(
            pk(13, 1, std::string(1, '\0')), [](const Packet& v) { return v.port == 13 && v.channel == 1; },
            [this, shared](Result<Packet> v) {
              if (!v) return (*shared)(v.error());
              if (v->data.size() < 2 || static_cast<uint8_t>(v->data[1]) < 4) {
                return (*shared)(Error{Errc::kPermanent, "crazyflie: protocol version below 4 (no V2 TOC)"});
              }
              request(
                  pk(5, 1, std::string(1, '\x05')),
                  [](const Packet& x) { return x.port == 5 && x.channel == 1 && !x.data.empty() && x.data[0] == 5; },
                  [this, shared](Result<Packet> x) {
                    if (!x) return (*shared)(x.error());
                    fetch_toc(5, [this, shared](Status s) {
                      if (!s) return (*shared)(s);
                      fetch_toc(2, [this, shared](Status t) {
                        if (t) {
                          lifecycle_ = Lifecycle::kInactive;
                          health_ = {};
                          // From now on: zero-thrust setpoints and the e-stop watchdog
                          // at 20 Hz. They keep the link (and its log blocks) alive,
                          // and if this process dies the drone locks within 1 s.
                          spin(0.0);
                        }
                        (*shared)(std::move(t));
                      });
                    });
                  });
            });
      });
}

void CrtpDrone::fetch_toc(uint8_t port, std::function<void(Status)> done) {
  auto& toc = port == 5 ? log_toc_ : param_toc_;
  toc.clear();
  request(
      pk(port, 0, std::string(1, '\x03')),
      [port](const Packet& r) { return r.port == port && r.channel == 0 && !r.data.empty() && r.data[0] == 3; },
      [this, port, done = std::move(done), &toc](Result<Packet> r) {
        if (!r) return done(r.error());
        if (r->data.size() < 7) return done(Error{Errc::kTransient, "crazyflie: short TOC info"});
        uint16_t n = 0;
        std::memcpy(&n, r->data.data() + 1, 2);
        auto next = std::make_shared<std::function<void(uint16_t)>>();
        *next = [this, port, n, next, done, &toc](uint16_t id) {
          if (id == n) return done(ok_status());
          request(
              pk(port, 0, std::string(1, '\x02') + u16(id)),
              [port, id](const Packet& x) {
                return x.port == port && x.channel == 0 && x.data.size() >= 3 && x.data[0] == 2 &&
                       static_cast<uint8_t>(x.data[1]) == (id & 0xff) && static_cast<uint8_t>(x.data[2]) == (id >> 8);
              },
              [next, id, done, &toc](Result<Packet> x) {
                if (!x) return done(x.error());
                const auto item = crtp::decode_toc_item(x->data);
                if (!item) return done(Error{Errc::kTransient, "crazyflie: malformed TOC item " + std::to_string(id)});
                toc[item->group + "." + item->name] = *item;
                (*next)(static_cast<uint16_t>(id + 1));
              });
        };
        (*next)(0);
      });
}

void CrtpDrone::set_param(const std::string& name, double value, Done done) {
  auto it = param_toc_.find(name);
  if (it == param_toc_.end()) return done(Error{Errc::kInvalidArgument, "crazyflie: no parameter '" + name + "'"});
  if (it->second.type & crtp::ptype::kReadOnly)
    return done(Error{Errc::kInvalidArgument, "crazyflie: parameter '" + name + "' is read-only"});
  std::string d = u16(it->second.id);
  crtp::pack_param_value(d, it->second.type, value);
  const std::string expect = d;
  request(
      pk(2, 2, d),
      [expect](const Packet& r) { return r.port == 2 && r.channel == 2 && r.data.substr(0, 2) == expect.substr(0, 2); },
      [done = std::move(done), name, expect](Result<Packet> r) {
        if (!r) return done(r.error());
        if (r->data != expect) return done(Error{Errc::kRejected, "crazyflie: writing '" + name + "' was refused"});
        done(ok_status());
      });
}

void CrtpDrone::start_log(uint8_t id, const std::vector<std::string>& vars, int period_ms, Sink sink, Done done) {
  if (period_ms < 10 || period_ms > 2540 || period_ms % 10) {
    return done(Error{Errc::kInvalidArgument, "crazyflie: log period must be 10..2540 ms in steps of 10"});
  }
  std::string create{'\x06', static_cast<char>(id)};
  std::vector<std::pair<std::string, uint8_t>> ops;
  int size = 0;
  for (const auto& v : vars) {
    auto it = log_toc_.find(v);
    if (it == log_toc_.end()) return done(Error{Errc::kInvalidArgument, "crazyflie: no log variable '" + v + "'"});
    size += crtp::log_size(it->second.type);
    if (size > 26)
      return done(Error{Errc::kInvalidArgument,
                        "crazyflie: log block " + std::to_string(id) + " exceeds 26 bytes at '" + v + "'"});
    create += static_cast<char>(it->second.type | it->second.type << 4);
    create += u16(it->second.id);
    ops.emplace_back(v, it->second.type);
  }
  auto ctl = [id](uint8_t cmd) {
    return [id, cmd](const Packet& r) {
      return r.port == 5 && r.channel == 1 && r.data.size() >= 3 && static_cast<uint8_t>(r.data[0]) == cmd &&
             static_cast<uint8_t>(r.data[1]) == id;
    };
  };
  request(pk(5, 1, create), ctl(0x06), [this, id, period_ms, ops, sink, done, ctl](Result<Packet> r) mutable {
    if (!r) return done(r.error());
    const auto err = static_cast<uint8_t>(r->data[2]);
    if (err != 0 && err != crtp::errno_::kExist) {
      return done(Error{Errc::kRejected, "crazyflie: creating log block " + std::to_string(id) + " failed with errno " +
                                             std::to_string(err)});
    }
    blocks_[id] = {ops, std::move(sink)};
    request(pk(5, 1, std::string{'\x03', static_cast<char>(id), static_cast<char>(period_ms / 10)}), ctl(0x03),
            [done, id](Result<Packet> s) {
              if (!s) return done(s.error());
              if (s->data[2] != 0)
                return done(Error{Errc::kRejected, "crazyflie: starting log block " + std::to_string(id) + " failed"});
              done(ok_status());
            });
  });
}

void CrtpDrone::stop_log(uint8_t id, Done done) {
  request(
      pk(5, 1, std::string{'\x02', static_cast<char>(id)}),
      [id](const Packet& r) {
        return r.port == 5 && r.channel == 1 && r.data.size() >= 2 && r.data[0] == 2 &&
               static_cast<uint8_t>(r.data[1]) == id;
      },
      [this, id, done = std::move(done)](Result<Packet> r) {
        blocks_.erase(id);
        done(r ? ok_status() : Status(r.error()));
      });
}

void CrtpDrone::spin(double thrust) {
  thrust_ = std::clamp(thrust, 0.0, 1.0);
  if (!spinning_) {
    spinning_ = true;
    thrust_unlocked_ = false;
    setpoint_tick();
  }
}

void CrtpDrone::setpoint_tick() {
  // Watchdog first: from the first one, silence longer than 1000 ms locks the drone.
  send_raw(pk(6, 1, std::string(1, '\x04')));
  std::string sp(12, '\0');
  // Motor ratio = thrust / 65535 for a level setpoint; the firmware clamps thrust at 60000 and
  // needs one thrust-0 setpoint before it accepts any other.
  const double t = thrust_unlocked_ ? std::min(60000.0, thrust_ * 65535) : 0.0;
  thrust_unlocked_ = true;
  sp += u16(static_cast<uint16_t>(std::lround(t)));
  send_raw(pk(3, 0, sp));
  setpoint_timer_.expires_after(seconds(0.05));
  setpoint_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (!ec && *alive && spinning_) setpoint_tick();
  });
}

void CrtpDrone::estop() {
  send_raw(pk(9, 1, std::string(1, '\x03')));
  send_raw(pk(6, 1, std::string(1, '\x03')));
  thrust_ = 0;
}

void CrtpDrone::supervisor_state(std::function<void(Result<uint16_t>)> done) {
  request(
      pk(9, 0, std::string(1, '\x0C')),
      [](const Packet& r) {
        return r.port == 9 && r.channel == 0 && !r.data.empty() && static_cast<uint8_t>(r.data[0]) == 0x8C;
      },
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
  return health_;
}

void CrtpDrone::close() {
  blocks_.clear();
  spinning_ = false;
  setpoint_timer_.cancel();
  timeout_.cancel();
  auto q = std::move(queue_);
  queue_.clear();
  in_flight_ = false;
  for (auto& p : q) p.done(Error{Errc::kCancelled, "crazyflie: closed"});
  boost::system::error_code ec;
  sock_.close(ec);
  lifecycle_ = Lifecycle::kUnconfigured;
}

}  // namespace rig::devices
