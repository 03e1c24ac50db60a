#include "sim/devices/crazyflie_device.hpp"

#include "crazyflie_bytes.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace rig::sim {
namespace crtp = protocols::crtp;
using crtp::Packet;
using namespace cfbytes;

namespace {
constexpr double kSensorDt = 0.01;                 // flow deck and estimator task: 100 Hz
constexpr double kNpix = 35, kThetaPix = 0.71674;  // PMW3901: pixels across its 42° field of view
constexpr double kCountsPerPx = 10;                // motion counts are 1/10 pixel (BatDeck paper, §V)
constexpr double kRad2Deg = 180.0 / std::numbers::pi;
constexpr double kG = 9.81;
constexpr double kZRangePeriodS = 0.025;

}  // namespace

Crazyflie::Crazyflie(boost::asio::io_context& io, World& world, const SimTime& time, CrazyflieConfig cfg, uint64_t seed)
    : io_(io), world_(world), time_(time), cfg_(cfg), rng_(hash_seed(seed, 71)), sensor_timer_(io) {
  params_ = param_table();
  namespace L = crtp::ltype;
  // The body at the instant being logged (a block's grid instant), not whenever this process runs.
  auto body = [this] { return world_.body(sample_t_); };
  logs_ = {
      {"motion", "deltaX", L::kInt16, [this] { return flow_delta_[0]; }},
      {"motion", "deltaY", L::kInt16, [this] { return flow_delta_[1]; }},
      {"motion", "squal", L::kUint8, [this] { return squal_; }},
      {"range", "zrange", L::kUint16, [this] { return zrange_mm_; }},
      {"stateEstimate", "vx", L::kFloat, [this] { return v_est_; }},
      {"stateEstimate", "vy", L::kFloat, [this] { return 0.01 * rng_.normal(); }},
      {"stateEstimate", "vz", L::kFloat, [body] { return body().vel.z; }},
      {"gyro", "x", L::kFloat, [this] { return 0.05 * rng_.normal(); }},
      {"gyro", "y", L::kFloat,
       [this, body] { return body().pitch_rate * kRad2Deg + gyro_bias_ + 0.05 * rng_.normal(); }},
      {"gyro", "z", L::kFloat, [this] { return 0.05 * rng_.normal(); }},
      {"acc", "x", L::kFloat,
       [this, body] {
         const auto b = body();
         return (b.acc.x + kG * b.pitch) / kG + 0.004 * rng_.normal();
       }},
      {"acc", "y", L::kFloat, [this] { return 0.004 * rng_.normal(); }},
      {"acc", "z", L::kFloat, [this, body] { return 1.0 + body().acc.z / kG + 0.004 * rng_.normal(); }},
      {"pm", "vbat", L::kFloat, [this] { return vbat_; }},
      {"motor", "m1", L::kUint16, [this] { return motor_ratio_[0]; }},
      {"motor", "m2", L::kUint16, [this] { return motor_ratio_[1]; }},
      {"motor", "m3", L::kUint16, [this] { return motor_ratio_[2]; }},
      {"motor", "m4", L::kUint16, [this] { return motor_ratio_[3]; }},
      {"supervisor", "info", L::kUint16, [this] { return supervisor_bits(); }},
      {"stateEstimate", "x", L::kFloat, [body] { return body().pos.x; }},
      {"stateEstimate", "y", L::kFloat, [body] { return body().pos.y; }},
      {"stateEstimate", "z", L::kFloat, [body] { return body().pos.z; }},
      {"stateEstimate", "pitch", L::kFloat, [body] { return body().pitch * kRad2Deg; }},
      {"pm", "state", L::kInt8, [] { return 0.0; }},  // on battery
      {"pm", "batteryLevel", L::kUint8,
       [this] { return std::clamp(std::round((vbat_ - 3.0) / 1.2 * 100), 0.0, 100.0); }},
      {"sys", "canfly", L::kUint8, [this] { return armed_ && !locked_ ? 1.0 : 0.0; }},
      {"sys", "isFlying", L::kUint8, [this] { return flying_ ? 1.0 : 0.0; }},
  };
  gyro_bias_ = 0.2 * rng_.normal();
  t_sensor_ = time_.now() - kSensorDt;
  sensor_tick();
}

// Entering Locked disarms (supervisor.c): the info then reads 0x44 (auto-arm | locked), and
// cflib's is_armed is false.
void Crazyflie::lock() {
  locked_ = true;
  armed_ = false;
}

// With no trajectory loaded the high-level planner reports "finished" (bit 9): 0x020E idle,
// 0x021E flying, 0x0244 locked.
uint16_t Crazyflie::supervisor_bits() const {
  const bool can_fly = armed_ && !locked_;
  namespace S = crtp::supervisor;
  return static_cast<uint16_t>((!armed_ && !locked_ ? S::kCanBeArmed : 0) | (armed_ ? S::kIsArmed : 0) | S::kAutoArm |
                               (can_fly ? S::kCanFly : 0) | (!locked_ && (flying_ || level_out_) ? S::kIsFlying : 0) |
                               (locked_ ? S::kLocked : 0) | S::kTrajectoryFinished);
}

uint32_t Crazyflie::toc_crc(bool log) const {
  std::string s = log ? "log" : "param";
  if (log) {
    for (const auto& v : logs_) s += static_cast<char>(v.type) + v.group + "." + v.name;
  } else {
    for (const auto& p : params_) s += static_cast<char>(p.type) + p.group + "." + p.name;
  }
  return crc32(s);
}

int Crazyflie::find_param(const std::string& g, const std::string& n) const {
  for (std::size_t i = 0; i < params_.size(); ++i)
    if (params_[i].group == g && params_[i].name == n) return static_cast<int>(i);
  return -1;
}

void Crazyflie::send(uint8_t port, uint8_t channel, std::string data, bool reuse) {
  if (sink_ && time_.now() >= dead_until_) sink_(Packet{port, channel, std::move(data), reuse && request_bits_});
}

void Crazyflie::receive(const Packet& p, Sink sink) {
  const double now = time_.now();
  if (now < dead_until_) return;  // link loss: the radio hears nothing
  sink_ = std::move(sink);
  request_bits_ = p.link_bits;
  last_rx_ = now;
  switch (p.port) {
    case crtp::port::kLink:
      return link_port(p);
    case crtp::port::kPlatform:
      return platform_port(p);
    case crtp::port::kMem:
      return mem_port(p);
    case crtp::port::kParam:
      return param_port(p);
    case crtp::port::kLog:
      return log_port(p);
    case crtp::port::kSupervisor:
      return supervisor_port(p);
    case crtp::port::kLocalization:
      if (p.channel == crtp::localization::kGenericChannel) {
        if (first_byte(p) == crtp::localization::kEmergencyStop) lock();  // latching
        if (first_byte(p) == crtp::localization::kEmergencyStopWatchdog) {
          estop_wd_armed_ = true;
          estop_wd_last_ = now;
        }
      }
      return;
    case crtp::port::kCommander:
      return rpyt_port(p);
    case crtp::port::kGenericSetpoint:
      return generic_port(p);
    default:
      return;
  }
}

void Crazyflie::link_port(const Packet& p) {
  namespace L = crtp::link;
  if (p.channel == L::kSource && first_byte(p) == L::kSourceRequest) {
    std::string src(L::kSourceMagic);
    src.resize(L::kSourceReplySize, '\0');
    return send(crtp::port::kLink, L::kSource, src);
  }
  if (p.channel == L::kEcho) return send(crtp::port::kLink, L::kEcho, p.data, true);  // unchanged
  // sink and null packets: nothing
}

void Crazyflie::platform_port(const Packet& p) {
  namespace P = crtp::platform;
  if (p.channel == P::kVersionChannel && first_byte(p) == P::kGetProtocolVersion) {
    std::string v(1, static_cast<char>(P::kGetProtocolVersion));
    v += static_cast<char>(cfg_.protocol_version);
    v += std::string(3, '\0');
    return send(crtp::port::kPlatform, P::kVersionChannel, v, true);  // int32
  }
  if (p.channel != P::kCommandChannel) return;
  if (first_byte(p) == P::kArmSystem && p.data.size() >= 2) {  // the deprecated arming path
    const bool arm = p.data[1] != 0;
    const bool ok = !locked_ && !flying_;
    if (ok) armed_ = arm;
    // Size 2: the firmware cuts isArmed off.
    return send(crtp::port::kPlatform, P::kCommandChannel, bytes({P::kArmSystem, ok ? uint8_t{1} : uint8_t{0}}), true);
  }
  send(crtp::port::kPlatform, P::kCommandChannel, p.data, true);
}

void Crazyflie::log_port(const Packet& p) {
  namespace L = crtp::logging;
  const auto& d = p.data;
  const uint8_t port = crtp::port::kLog;
  if (p.channel == L::kTocChannel) {
    if (first_byte(p) == crtp::toc::kGetInfoV2)
      return send(port, L::kTocChannel, toc_info(logs_.size(), toc_crc(true)) + bytes({L::kMaxBlocks, L::kMaxOps}));
    if (first_byte(p) == crtp::toc::kGetItemV2 && d.size() >= 3) {
      const uint16_t id = le<uint16_t>(d, 1);
      if (id >= logs_.size()) return send(port, L::kTocChannel, bytes({crtp::toc::kGetItemV2}));
      const auto& v = logs_[id];
      return send(port, L::kTocChannel, crtp::encode_toc_item({id, v.type, v.group, v.name}));
    }
    return;
  }
  if (p.channel == L::kControlChannel) log_control(p);
}

void Crazyflie::log_control(const Packet& p) {
  const auto& d = p.data;
  if (d.empty()) return;
  const uint8_t cmd = static_cast<uint8_t>(d[0]);
  const uint8_t id = d.size() > 1 ? static_cast<uint8_t>(d[1]) : 0;
  uint8_t ret = crtp::errno_::kNoExec;
  auto append = [&](Block& b) -> uint8_t {
    int size = 0;
    for (const auto& [var, fetch] : b.ops) size += crtp::log_size(fetch);
    std::vector<std::pair<std::size_t, uint8_t>> add;
    for (std::size_t k = 2; k + 3 <= d.size(); k += 3) {
      const uint8_t type = static_cast<uint8_t>(d[k]);
      const uint16_t var = le<uint16_t>(d, k + 1);
      if (var == crtp::logging::kRawMemoryVar || var >= logs_.size())
        return crtp::errno_::kNoEnt;  // raw memory: not simulated
      const uint8_t fetch = type & 0x0F;
      if (crtp::log_size(fetch) == 0) return crtp::errno_::kNoEnt;
      size += crtp::log_size(fetch);
      if (size > crtp::logging::kMaxBlockBytes) return crtp::errno_::kTooBig;
      add.emplace_back(var, fetch);
    }
    b.ops.insert(b.ops.end(), add.begin(), add.end());
    return crtp::errno_::kOk;
  };
  namespace L = crtp::logging;
  switch (cmd) {
    case L::kCreateBlockV2:
      if (blocks_.count(id)) {
        ret = crtp::errno_::kExist;
      } else if (blocks_.size() >= L::kMaxBlocks) {
        ret = crtp::errno_::kNoMem;
      } else {
        Block b;
        ret = append(b);
        if (ret == crtp::errno_::kOk) blocks_.emplace(id, std::move(b));
      }
      break;
    case L::kAppendBlockV2:
      ret = blocks_.count(id) ? append(blocks_.at(id)) : crtp::errno_::kNoEnt;
      break;
    case L::kDeleteBlock:
      ret = blocks_.erase(id) ? crtp::errno_::kOk : crtp::errno_::kNoEnt;
      break;
    case L::kStartBlock:      // period in 10 ms units
    case L::kStartBlockV2: {  // period in ms (u16)
      auto it = blocks_.find(id);
      if (it == blocks_.end()) {
        ret = crtp::errno_::kNoEnt;
        break;
      }
      const int period = cmd == L::kStartBlock ? (d.size() > 2 ? static_cast<uint8_t>(d[2]) * L::kPeriodUnitMs : 0)
                                               : le<uint16_t>(d, 2);
      it->second.period_ms = period;
      it->second.running = true;
      it->second.timer = std::make_unique<boost::asio::steady_timer>(io_);
      run_block(id, ++block_gen_, time_.now());
      ret = crtp::errno_::kOk;
      break;
    }
    case L::kStopBlock: {
      auto it = blocks_.find(id);
      if (it == blocks_.end()) {
        ret = crtp::errno_::kNoEnt;
      } else {
        it->second.running = false;
        if (it->second.timer) it->second.timer->cancel();
        ret = crtp::errno_::kOk;
      }
      break;
    }
    case L::kReset:
      blocks_.clear();
      ret = crtp::errno_::kOk;
      break;
    default:
      break;
  }
  send(crtp::port::kLog, L::kControlChannel, bytes({cmd, id, ret}), true);
}

// Samples on the block's own grid (due, due + period, …) in absolute time, stamped with the grid
// instant: a late process sends late but on time, so 100 Hz stays 100.0 Hz. After a stall of
// more than a second (a suspended process) the grid restarts rather than bursting.
void Crazyflie::run_block(uint8_t id, uint64_t gen, double due) {
  auto it = blocks_.find(id);
  if (it == blocks_.end() || !it->second.running) return;
  Block& b = it->second;
  lag_.record(std::max(0.0, time_.now() - due));
  advance_sensors(due);  // the values at the block's own instant, however late this runs
  sample_t_ = due;
  crtp::LogData ld;
  ld.block = id;
  ld.timestamp_ms = static_cast<uint32_t>(static_cast<int64_t>(world_.clock("crazyflie").local(due) * 1000)) & 0xFFFFFF;
  for (const auto& [var, fetch] : b.ops) crtp::pack_log_value(ld.values, fetch, logs_[var].value());
  send(crtp::port::kLog, crtp::logging::kDataChannel, crtp::encode_log_data(ld));
  if (b.period_ms <= 0) {
    b.running = false;  // one shot
    return;
  }
  double next = due + b.period_ms * 1e-3;
  if (next < time_.now() - 1.0) next = time_.now();
  b.timer->expires_at(time_.at(next));
  b.timer->async_wait([this, id, gen, next](boost::system::error_code ec) {
    if (!ec) run_block(id, gen, next);
  });
}

void Crazyflie::supervisor_port(const Packet& p) {
  namespace S = crtp::supervisor;
  const auto& d = p.data;
  if (d.empty()) return;
  const uint8_t cmd = static_cast<uint8_t>(d[0]);
  const uint8_t reply = S::kReplyBit | cmd;
  if (p.channel == S::kInfoChannel) {
    if (cmd == S::kGetStateBitfield)
      return send(crtp::port::kSupervisor, S::kInfoChannel, bytes({reply}) + u16(supervisor_bits()));
    if (cmd >= 1 && cmd < S::kGetStateBitfield) {  // one bit each, canBeArmed first
      const bool bit = (supervisor_bits() >> (cmd - 1)) & 1;
      return send(crtp::port::kSupervisor, S::kInfoChannel, bytes({reply, bit ? uint8_t{1} : uint8_t{0}}));
    }
    return;
  }
  if (cmd == S::kArmSystem && d.size() >= 2) {
    const bool arm = d[1] != 0;
    const bool ok = !locked_ && !flying_;
    if (ok) armed_ = arm;
    return send(crtp::port::kSupervisor, S::kCommandChannel,
                bytes({reply, ok ? uint8_t{1} : uint8_t{0}, armed_ ? uint8_t{1} : uint8_t{0}}));
  }
  if (cmd == S::kRecoverSystem) return send(crtp::port::kSupervisor, S::kCommandChannel, bytes({reply, 0, 1}));
  if (cmd == S::kEmergencyStop) lock();
  if (cmd == S::kEmergencyStopWatchdog) {
    estop_wd_armed_ = true;
    estop_wd_last_ = time_.now();
  }
  update_motors(time_.now());
}

// The flow deck and the estimator run on a 100 Hz grid in absolute time, each step computing the
// world at its own grid instant: a late process catches up with the samples it owed, never samples
// "now" (docs/architecture.md §3.1).
void Crazyflie::sensor_tick() {
  const double now = time_.now();
  high_level_feed();
  update_motors(now);
  // Link loss: the firmware deletes every log block once the link has been silent too long.
  if (!blocks_.empty() && now - last_rx_ > cfg_.link_timeout_s) blocks_.clear();
  // One step per tick: after a stall the owed ticks (and the log blocks due between them) run in
  // expiry order, so no block reads a step later than its own instant.
  advance_sensors(std::min(now, t_sensor_ + kSensorDt));
  sensor_timer_.expires_at(time_.at(t_sensor_ + kSensorDt));
  sensor_timer_.async_wait([this](boost::system::error_code ec) {
    if (!ec) sensor_tick();
  });
}

void Crazyflie::advance_sensors(double t) {
  if (t - t_sensor_ > 1.0) t_sensor_ = t - kSensorDt;  // after a suspension the grid restarts
  while (t_sensor_ + kSensorDt <= t + 1e-9) {
    t_sensor_ += kSensorDt;
    sensor_step(t_sensor_, kSensorDt);
  }
}

void Crazyflie::sensor_step(double now, double dt) {
  const BodyState b = world_.body(now);
  const double h = std::max(0.02, b.pos.z - world_.config().platform.sensor_below_com_m);
  // PMW3901: the motion registers accumulate until read; texture and light set quality and noise.
  const Surface& s = world_.surface(world_.surface_at(b.pos.x));
  const double quality = std::clamp(s.optical_texture * cfg_.light, 0.0, 1.0);
  squal_ = std::clamp(std::round(10 + 140 * quality + 5 * rng_.normal()), 0.0, 255.0);
  const double px_per_rad = kNpix / kThetaPix;
  // Tracking noise per frame: 0.08 px on a feature-rich floor, ~0.17 px on a featureless one;
  // and on a featureless floor the sensor often loses track and reports no motion for a frame
  // (the failure that biases the EKF toward zero). Calibrated on the paper's table (flow MSE
  // 0.112 on the table and 0.009 on the carpet, EKF 0.082 and 0.001).
  const double lost = 1 - quality;
  const double sigma = kCountsPerPx * (0.08 + 0.1 * lost * lost);
  const bool tracking = rng_.uniform() >= 0.25 * lost * lost;
  const double truth = tracking ? kCountsPerPx * dt * px_per_rad * (b.vel.x / h - b.pitch_rate) : 0.0;
  flow_accum_[0] += truth + sigma * rng_.normal();
  flow_accum_[1] += sigma * rng_.normal();
  for (std::size_t i = 0; i < 2; ++i) {
    flow_delta_[i] = std::trunc(flow_accum_[i]);
    flow_accum_[i] -= flow_delta_[i];
  }
  // VL53L1 ToF: a new range every 25 ms (zranger2.c: vTaskDelayUntil(M2T(25))).
  if (now >= next_zrange_ - 1e-9) {
    zrange_mm_ = std::clamp(std::round(h * 1000 + 1.5 * rng_.normal()), 0.0, 65535.0);
    next_zrange_ = std::max(next_zrange_ + kZRangePeriodS, now - kZRangePeriodS);  // its own 25 ms grid
  }
  // Stand-in for the EKF: integrate the accelerometer, pull toward flow with a quality gain.
  const double v_flow = (flow_delta_[0] / (kCountsPerPx * dt * px_per_rad) + b.pitch_rate) * zrange_mm_ / 1000;
  v_est_ += (b.acc.x + 0.02 * rng_.normal()) * dt;
  // The EKF leans on flow as its velocity measurement (it has nothing else along X), so on a
  // featureless floor the frames with no motion pull it toward zero.
  v_est_ += 0.25 * (v_flow - v_est_);
  vbat_ = 4.1 - 0.35 * thrust_ - 2e-5 * now + 0.005 * rng_.normal();
}

}  // namespace rig::sim
