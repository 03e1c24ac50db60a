#include "sim/devices/evalkit_device.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include <boost/asio/post.hpp>

namespace rig::sim {

namespace {
// Readout complete → the record reaches the firmware: the kit's record queue. Constant on a real
// kit; here it also hides the simulator's synthesis time, so the host sees a fixed delay floor
// whatever the surface costs to synthesise.
constexpr double kDataPathS = 4e-3;
constexpr std::size_t kPtyWindow = 2048;  // bytes handed to the pty ahead of the line
constexpr auto kDrainTick = std::chrono::milliseconds(1);

EvalKitDevice* self(void* ctx) {
  return static_cast<EvalKitDevice*>(ctx);
}
}  // namespace

kit_board_t EvalKitDevice::board_for(EvalKitDevice* dev, double baud, uint16_t tx_cycles) {
  kit_board_t b{};
  b.ctx = dev;
  b.num_sensors = static_cast<uint8_t>(std::min<std::size_t>(dev->worker_.devices().size(), KIT_MAX_SENSORS));
  b.uart_baud = baud > 0 ? static_cast<uint32_t>(baud) : EVALKIT_DEFAULT_BAUD;
  b.default_tx_cycles = tx_cycles;
  b.ch_get_frequency = [](void* c, uint8_t d) {
    return static_cast<uint32_t>(std::lround(self(c)->worker_.devices().at(d).fop_hz));
  };
  b.ch_get_part_number = [](void*, uint8_t) -> uint16_t { return 10201; };
  b.ch_meas_config = [](void* c, uint8_t d, uint8_t odr, uint16_t n, uint16_t, uint8_t) -> uint8_t {
    auto& s = self(c)->sensors_.at(d);
    s.odr = odr;
    s.samples = n;
    return KIT_RET_OK;
  };
  b.ch_set_mode = [](void* c, uint8_t d, kit_ch_mode_t m) -> uint8_t {
    self(c)->sensors_.at(d).mode = m;
    return KIT_RET_OK;
  };
  b.ch_group_trigger = [](void* c) { self(c)->trigger(); };
  b.ch_get_iq_data = [](void* c, uint8_t d, kit_iq_sample_t* buf, uint16_t start, uint16_t n) -> uint8_t {
    const auto& s = self(c)->sensors_.at(d);
    if (s.readout_fails || !s.last || start + n > s.last->iq.size()) return KIT_RET_ERR;
    for (uint16_t k = 0; k < n; ++k) buf[k] = {s.last->iq[start + k].q, s.last->iq[start + k].i};
    return KIT_RET_OK;
  };
  b.ch_get_range = [](void* c, uint8_t d, kit_ch_range_t type) -> uint32_t {
    const auto& s = self(c)->sensors_.at(d);
    if (!s.last || !s.last->detected) return KIT_CH_NO_TARGET;
    const auto q5 = static_cast<uint32_t>(std::lround(s.last->range_m * 32000.0));
    return type == KIT_CH_RANGE_ECHO_ONE_WAY ? q5 : 2 * q5;  // direct and round trip: the whole path
  };
  b.ch_get_amplitude = [](void* c, uint8_t d) -> uint16_t {
    const auto& s = self(c)->sensors_.at(d);
    return s.last ? static_cast<uint16_t>(std::min(65535.0f, s.last->peak_lsb)) : 0;
  };
  b.sensor_fault = [](void* c, uint8_t d) -> const char* {
    const auto& f = self(c)->faults_;
    if (f.no_echo_sensor == d) return "no-echo";
    if (f.saturate_sensor == d) return "saturated";
    return nullptr;
  };
  b.timer_now_us = [](void* c) { return self(c)->now_us(); };
  b.timer_wake_at = [](void* c, uint64_t t) { self(c)->wake_at(t); };
  b.uart_tx_kick = [](void* c) {
    auto* me = self(c);
    if (me->draining_) return;
    me->draining_ = true;
    boost::asio::post(me->io_, [me, alive = me->alive_] {
      if (*alive) me->drain();
    });
  };
  return b;
}

EvalKitDevice::EvalKitDevice(boost::asio::io_context& io, World& world, const SimTime& time, IqWorker& worker,
                             std::string link, double baud)
    : io_(io),
      world_(world),
      time_(time),
      worker_(worker),
      pty_(io, std::move(link), baud),
      wake_timer_(io),
      deliver_timer_(io),
      drain_timer_(io),
      board_(board_for(this, baud, static_cast<uint16_t>(world.config().acoustics.tx_cycles))),
      kit_(std::make_unique<kit_t>()) {
  kit_init(kit_.get(), &board_);
  pty_.start([this](std::string_view b) { on_bytes(b); });
}

EvalKitDevice::~EvalKitDevice() {
  *alive_ = false;
}

void EvalKitDevice::on_bytes(std::string_view b) {
  kit_uart_rx(kit_.get(), reinterpret_cast<const uint8_t*>(b.data()), b.size());
  poll();
}

void EvalKitDevice::poll() {
  kit_poll(kit_.get());
}

// ---- the timer seam ------------------------------------------------------------------------------

uint64_t EvalKitDevice::now_us() {
  const double local = world_.clock("evalkit").local_exact(time_.now());
  const auto real = static_cast<uint64_t>(std::llround(std::max(0.0, local) * 1e6));
  return std::min(real, alarm_us_);  // an overdue wake-up is served at the time it was due
}

double EvalKitDevice::world_time_of(uint64_t kit_us) const {
  const auto& p = world_.clock("evalkit").params();
  return (static_cast<double>(kit_us) * 1e-6 - p.offset_s) / (1 + p.drift_ppm * 1e-6);
}

void EvalKitDevice::wake_at(uint64_t t_us) {
  alarm_us_ = t_us;
  if (t_us == UINT64_MAX) {
    wake_timer_.cancel();
    return;
  }
  wake_timer_.expires_at(time_.at(world_time_of(t_us)));
  wake_timer_.async_wait([this, alive = alive_, t_us](boost::system::error_code ec) {
    if (ec || !*alive || alarm_us_ != t_us) return;
    poll();
  });
}

// ---- the sensor seam -----------------------------------------------------------------------------

void EvalKitDevice::trigger() {
  int tx = -1, rx = -1;
  for (std::size_t d = 0; d < board_.num_sensors; ++d) {
    if (sensors_[d].mode == KIT_CH_MODE_TRIGGERED_TX_RX) tx = static_cast<int>(d);
    if (sensors_[d].mode == KIT_CH_MODE_TRIGGERED_RX_ONLY) rx = static_cast<int>(d);
  }
  if (tx < 0) return;   // nothing transmits: no measurement, no data-ready
  if (rx < 0) rx = tx;  // pulse-echo
  synthesise(static_cast<uint8_t>(tx), static_cast<uint8_t>(rx), world_time_of(now_us()));
}

// The record is synthesised once its window is over (the world's motion then known), and its
// data-ready is due after the kit's overhead and data path, in trigger order.
void EvalKitDevice::synthesise(uint8_t tx, uint8_t rx, double t_trig) {
  const auto& s = sensors_[rx];
  const double window = s.samples / (worker_.devices().at(rx).fop_hz / s.odr);
  const double overhead = kit_overhead_us(kit_.get()) * 1e-6;
  const auto due = time_.at(t_trig + window + overhead + kDataPathS);
  auto t = std::make_shared<boost::asio::steady_timer>(io_, time_.at(t_trig + window + overhead));
  t->async_wait([this, alive = alive_, t, tx, rx, t_trig, window, due, odr = s.odr,
                 samples = s.samples](boost::system::error_code) {
    if (!*alive) return;
    IqJob job;
    job.motion = world_.snapshot(t_trig - 1e-3, t_trig + window + 1e-3);
    job.cond = world_.conditions();
    job.surface = world_.surface(world_.surface_at(job.motion->at(t_trig).pos.x));
    job.tx = tx;
    job.rx = rx;
    job.odr = odr;
    job.samples = samples;
    job.t_trig = t_trig;
    done_.push_back({rx, t_trig, {}, due, due, false});
    Done* slot = &done_.back();  // deque: stays valid until popped, which waits for `ready`
    ++records_seen_;
    worker_.submit(std::move(job), [this, alive, slot](SynthRecord rec) {
      if (!*alive) return;
      slot->rec = std::move(rec);
      slot->ready = true;
      slot->leave = slot->due + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                    std::chrono::duration<double>(faults_.lag_s));
      deliver();
    });
  });
}

// Records leave in trigger order, each at its due instant (later with the lag fault) or, when
// synthesis ran late, at once; the lag meter measures against the due instant.
void EvalKitDevice::deliver() {
  while (!done_.empty() && done_.front().ready) {
    Done& d = done_.front();
    const auto now = std::chrono::steady_clock::now();
    if (now < d.leave) {
      deliver_timer_.expires_at(d.leave);
      deliver_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
        if (!ec && *alive) deliver();
      });
      return;
    }
    lag_.record(std::chrono::duration<double>(now - d.due).count());
    auto& s = sensors_[d.rx];
    apply_faults(d.rx, d.t_trig, d.rec);
    s.last = std::move(d.rec);
    s.readout_fails = faults_.drop_records > 0;
    if (s.readout_fails) --faults_.drop_records;
    const uint8_t rx = d.rx;
    done_.pop_front();
    kit_data_ready(kit_.get(), rx);
    poll();
  }
}

void EvalKitDevice::apply_faults(uint8_t rx, double t_trig, SynthRecord& rec) {
  if (rx == faults_.no_echo_sensor) {
    // A receiver that hears nothing: its front end's noise floor only (the record's level is
    // lost, not the noise), so SNR-based gating sees no echo. Deterministic per record.
    std::mt19937 rng(static_cast<uint32_t>(records_seen_ * 2654435761u + rx));
    std::normal_distribution<double> noise(0.0, 25.0);
    for (auto& q : rec.iq)
      q = {static_cast<int16_t>(std::lround(noise(rng))), static_cast<int16_t>(std::lround(noise(rng)))};
    rec.detected = false;
  }
  if (rx == faults_.saturate_sensor) {
    for (auto& q : rec.iq) {
      const double m = std::hypot(q.i, q.q);
      const double g = m > 0 ? 25000.0 / m : 0.0;
      q = {static_cast<int16_t>(q.q * g), static_cast<int16_t>(q.i * g)};
    }
  }
  if (rx == faults_.drift_sensor) {
    const double phi = faults_.drift_rad + faults_.drift_rad_per_s * (t_trig - faults_.drift_t0_s);
    const double c = std::cos(phi), sn = std::sin(phi);
    for (auto& q : rec.iq) {
      const double i = q.i * c - q.q * sn, qq = q.i * sn + q.q * c;
      q = {static_cast<int16_t>(std::clamp(std::lround(qq), -32768L, 32767L)),
           static_cast<int16_t>(std::clamp(std::lround(i), -32768L, 32767L))};
    }
  }
}

// ---- the UART seam -------------------------------------------------------------------------------

// The firmware's ring into the pty, a window ahead of the line: bytes wait in the ring (where a
// host that stops reading makes the firmware count overruns), not in the pty.
void EvalKitDevice::drain() {
  draining_ = false;
  if (!pty_.is_open()) {
    // The USB-UART bridge is unplugged: the kit's UART still sends, into nothing.
    std::string lost(kit_uart_tx_pending(kit_.get()), '\0');
    kit_uart_tx_take(kit_.get(), reinterpret_cast<uint8_t*>(lost.data()), lost.size());
    garbage_.clear();
    at_line_start_ = true;
  } else if (pty_.queued() < kPtyWindow) {
    // Line noise lands between two lines or frames (records enter the ring whole).
    if (!garbage_.empty() && (at_line_start_ || kit_uart_tx_pending(kit_.get()) == 0))
      pty_.write(std::exchange(garbage_, {}));
    std::string out(kPtyWindow - pty_.queued(), '\0');
    out.resize(kit_uart_tx_take(kit_.get(), reinterpret_cast<uint8_t*>(out.data()), out.size()));
    if (!out.empty()) {
      at_line_start_ = out.back() == '\n';
      pty_.write(std::move(out));
    }
  }
  if (kit_uart_tx_pending(kit_.get()) == 0 && garbage_.empty()) return;
  draining_ = true;
  drain_timer_.expires_after(kDrainTick);
  drain_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (!ec && *alive) drain();
  });
}

void EvalKitDevice::inject_garbage(std::size_t n) {
  std::string g;
  for (std::size_t i = 0; i < n; ++i) {
    char c = static_cast<char>(garbage_rng_.next() & 0xff);
    if (c == '\n' || c == static_cast<char>(0xA5)) c = 0x01;  // garbage, not a well-formed line end or frame
    g += c;
  }
  garbage_ += g + "\r\n";
  if (!draining_) {
    draining_ = true;
    boost::asio::post(io_, [this, alive = alive_] {
      if (*alive) drain();
    });
  }
}

}  // namespace rig::sim
