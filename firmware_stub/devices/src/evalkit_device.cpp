#include "sim/devices/evalkit_device.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "rig/version.hpp"

namespace rig::sim {
namespace ek = protocols::evalkit;

namespace {
constexpr double kKitOverheadS = 1.0e-3;    // trigger set-up, interrupt, bookkeeping
constexpr double kSpiBytesPerS = 12e6 / 8;  // readout at 12 MHz
constexpr double kStartLeadS = 2e-3;
// Readout complete → first byte on the UART: the firmware's record queue. Constant on a real kit;
// here it also hides the simulator's synthesis time, so the host sees a fixed delay floor whatever
// the surface costs to synthesise (a record that takes longer leaves late and is counted).
constexpr double kDataPathS = 4e-3;
}  // namespace

EvalKitDevice::EvalKitDevice(boost::asio::io_context& io, World& world, const SimTime& time, IqWorker& worker,
                             std::string link, double baud)
    : io_(io),
      world_(world),
      time_(time),
      worker_(worker),
      pty_(io, std::move(link), baud),
      timer_(io),
      flush_timer_(io) {
  tx_cycles_ = world_.config().acoustics.tx_cycles;
  pty_.start([this](std::string_view b) { on_bytes(b); });
}

double EvalKitDevice::sample_rate() const {
  return worker_.devices().front().fop_hz / odr_;
}

double EvalKitDevice::overhead_s() const {
  const int sent = count_ > 0 ? count_ : samples_ - first_;
  return kKitOverheadS + 4.0 * sent / kSpiBytesPerS;
}

double EvalKitDevice::min_gap_s() const {
  return samples_ / sample_rate() + overhead_s();
}

void EvalKitDevice::on_bytes(std::string_view b) {
  for (char c : b) {
    if (c == '\n') {
      if (!discarding_) on_line(line_);
      discarding_ = false;
      line_.clear();
    } else if (c != '\r' && !discarding_) {
      line_ += c;
      if (line_.size() > ek::kMaxLine) {
        reply(ek::ErrReply{ek::ErrorCode::kLineTooLong, "line longer than 80 characters"});
        discarding_ = true;
        line_.clear();
      }
    }
  }
}

// Replies are printed synchronously (the firmware waits for room in its UART buffer), so they are
// never dropped; only data records are (docs: protocols/docs/evalkit.md, "overruns").
void EvalKitDevice::send_line(std::string s) {
  s += "\r\n";
  pty_.write(std::move(s));
}

void EvalKitDevice::reply(const ek::Reply& r) {
  send_line(ek::format_reply(r));
}

std::optional<std::string> EvalKitDevice::check_timing(const ek::Sequence& s, std::optional<uint32_t> period_us) const {
  const double min_gap = min_gap_s();
  double sum = 0;
  for (std::size_t i = 0; i < s.slots.size(); ++i) {
    const double g = s.slots[i].gap_us ? s.slots[i].gap_us * 1e-6 : min_gap;
    if (g + 1e-9 < min_gap) {
      return "slot " + std::to_string(i) + " gap " + std::to_string(s.slots[i].gap_us) + " us < minimum " +
             std::to_string(static_cast<long>(std::ceil(min_gap * 1e6))) + " us (record " +
             std::to_string(static_cast<long>(samples_ / sample_rate() * 1e6)) + " us + kit overhead " +
             std::to_string(static_cast<long>(overhead_s() * 1e6)) + " us)";
    }
    sum += g;
  }
  if (period_us && *period_us * 1e-6 + 1e-9 < sum) {
    return "period " + std::to_string(*period_us) + " us < sequence length " +
           std::to_string(static_cast<long>(std::ceil(sum * 1e6))) + " us";
  }
  return std::nullopt;
}

void EvalKitDevice::on_line(std::string_view line) {
  if (line.empty()) return;
  auto parsed = ek::parse_command(line);
  if (auto* e = std::get_if<ek::EvalKitError>(&parsed)) return reply(ek::ErrReply{e->code, e->reason});
  const auto& cmd = std::get<ek::Command>(parsed);
  const auto busy = [&](const char* what) {
    reply(ek::ErrReply{ek::ErrorCode::kBusy, std::string(what) + " not allowed while streaming: !stop first"});
  };
  if (std::holds_alternative<ek::Hello>(cmd)) {
    ek::HelloReply h;
    h.firmware = std::string("batrig-kit-") + kVersion;
    for (const auto& d : worker_.devices())
      h.sensors.emplace_back(d.spec.id, static_cast<uint32_t>(std::lround(d.fop_hz)));
    return reply(h);
  }
  if (auto* c = std::get_if<ek::Configure>(&cmd)) {
    if (running_) return busy("!cfg");
    const int odr = c->odr_div.value_or(odr_), samples = c->samples.value_or(samples_);
    const int first = c->first.value_or(first_), count = c->count.value_or(count_);
    if (first >= samples || first + count > samples) {
      return reply(ek::ErrReply{ek::ErrorCode::kBadArgument, "readout window first=" + std::to_string(first) +
                                                                 " count=" + std::to_string(count) +
                                                                 " exceeds samples=" + std::to_string(samples)});
    }
    const auto saved = std::make_tuple(odr_, samples_, first_, count_);
    odr_ = odr, samples_ = samples, first_ = first, count_ = count;
    if (auto why = check_timing(seq_, std::nullopt)) {
      std::tie(odr_, samples_, first_, count_) = saved;
      return reply(ek::ErrReply{ek::ErrorCode::kTiming, "with this configuration the sequence breaks timing: " + *why});
    }
    tx_cycles_ = c->tx_cycles.value_or(tx_cycles_);
    pretrig_ = c->pretrigger.value_or(pretrig_);
    return reply(ek::OkReply{"cfg"});
  }
  if (auto* s = std::get_if<ek::Sequence>(&cmd)) {
    if (running_) return busy("!seq");
    for (const auto& slot : s->slots) {
      if (slot.tx > 1 || slot.rx > 1) {
        return reply(ek::ErrReply{ek::ErrorCode::kBadArgument, "this kit has sensors A and B only"});
      }
    }
    if (auto why = check_timing(*s, std::nullopt)) return reply(ek::ErrReply{ek::ErrorCode::kTiming, *why});
    seq_ = *s;
    return reply(ek::OkReply{"seq"});
  }
  if (auto* st = std::get_if<ek::Start>(&cmd)) {
    if (running_) return busy("!start");
    if (auto why = check_timing(seq_, st->period_us)) return reply(ek::ErrReply{ek::ErrorCode::kTiming, *why});
    return start(st->count, st->period_us, false);
  }
  if (std::holds_alternative<ek::Once>(cmd)) {
    if (running_) return busy("!once");
    return start(1, std::nullopt, true);
  }
  if (std::holds_alternative<ek::Stop>(cmd)) {
    stop();
    // Records already triggered leave before the reply, as from the firmware's record queue, even
    // when synthesis made them late here; but no longer than LagMeter::kBehindS (a simulator that
    // far behind is reported as such, and what it never sent is counted there).
    if (pending_ == 0 && stops_due_ == 0) return reply(ek::OkReply{"stop"});
    if (stops_due_++ > 0) return;  // already flushing: this one is answered with the first
    flush_timer_.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(LagMeter::kBehindS)));
    flush_timer_.async_wait([this](boost::system::error_code ec) {
      if (!ec) finish_stop();
    });
    return;
  }
  if (std::holds_alternative<ek::Status>(cmd)) {
    ek::StatusReply r;
    r.running = running_;
    r.log_id = log_id_;
    r.records = records_;
    r.overruns = overruns_;
    r.odr_div = odr_;
    r.samples = samples_;
    r.first = first_;
    r.count = count_;
    r.binary = binary_;
    if (faults_.no_echo_sensor >= 0) r.fault = "no-echo:" + std::to_string(faults_.no_echo_sensor);
    if (faults_.saturate_sensor >= 0)
      r.fault += (r.fault.empty() ? "" : ",") + std::string("saturated:") + std::to_string(faults_.saturate_sensor);
    return reply(r);
  }
  if (std::holds_alternative<ek::Timing>(cmd)) {
    const int sent = count_ > 0 ? count_ : samples_ - first_;
    ek::TimingReply t;
    t.min_gap_us = static_cast<uint32_t>(std::ceil(min_gap_s() * 1e6));
    t.overhead_us = static_cast<uint32_t>(std::ceil(overhead_s() * 1e6));
    t.link_bytes_per_s = static_cast<uint32_t>(pty_.baud() / 10);
    t.record_bytes = static_cast<uint32_t>(binary_ ? 8 + 24 + 4 * sent : 60 + 13 * sent);
    return reply(t);
  }
  if (auto* m = std::get_if<ek::Mode>(&cmd)) {
    if (running_) return busy("!mode");
    binary_ = m->binary;
    return reply(ek::OkReply{"mode"});
  }
}

void EvalKitDevice::write_header() {
  const int sent = count_ > 0 ? count_ : samples_ - first_;
  const int n = first_ + sent;
  protocols::RsHeader h;
  h.sample_rate_sps = period_s_ > 0 ? std::optional<double>(seq_.slots.size() / period_s_) : std::nullopt;
  for (const auto& d : worker_.devices()) {
    protocols::RsSensorInfo s;
    s.id = d.spec.id;
    s.fop_hz = static_cast<uint32_t>(std::lround(d.fop_hz));
    s.nb_samples = n;
    s.first_skipped = first_;
    s.range_cm = protocols::rs_range_labels(protocols::rs_max_range_mm(n, d.fop_hz, odr_), n, first_, 1);
    h.sensors.push_back(std::move(s));
  }
  std::string out;
  protocols::rs_write_header(out, h);
  pty_.write(std::move(out));  // ch_log_init prints synchronously: never dropped
}

void EvalKitDevice::start(std::optional<uint32_t> count, std::optional<uint32_t> period_us, bool once) {
  finish_stop();  // a !start right behind a !stop: the stop's reply comes first
  ++generation_;
  running_ = true;
  ++log_id_;
  cycles_left_ = count;
  double sum = 0;
  for (const auto& s : seq_.slots) sum += s.gap_us ? s.gap_us * 1e-6 : min_gap_s();
  period_s_ = period_us ? std::max(sum, *period_us * 1e-6) : sum;
  cycle_ = 0;
  next_slot_ = 0;
  if (!once) reply(ek::OkReply{"start"});
  if (!binary_) write_header();
  // The firmware prints the header before it starts measuring: the first trigger waits for it.
  const double drain_s = pty_.baud() > 0 ? static_cast<double>(pty_.queued()) / (pty_.baud() / 10) : 0.0;
  cycle_t0_ = time_.now() + drain_s + kStartLeadS;
  schedule_next();
}

void EvalKitDevice::stop() {
  running_ = false;
  ++generation_;
  timer_.cancel();
}

void EvalKitDevice::finish_stop() {
  flush_timer_.cancel();
  for (; stops_due_ > 0; --stops_due_) reply(ek::OkReply{"stop"});
}

void EvalKitDevice::schedule_next() {
  if (!running_) return;
  if (next_slot_ == 0 && cycles_left_ && cycle_ >= *cycles_left_) {
    running_ = false;
    return;  // "#rig done" follows the last record (see emit)
  }
  double offset = 0;
  for (std::size_t i = 1; i <= next_slot_; ++i)
    offset += seq_.slots[i].gap_us ? seq_.slots[i].gap_us * 1e-6 : min_gap_s();
  const double t_trig = cycle_t0_ + static_cast<double>(cycle_) * period_s_ + offset;
  const double ready = t_trig + samples_ / sample_rate() + overhead_s();
  const std::size_t slot = next_slot_;
  if (++next_slot_ == seq_.slots.size()) {
    next_slot_ = 0;
    ++cycle_;
  }
  timer_.expires_at(time_.at(ready));
  timer_.async_wait([this, gen = generation_, slot, t_trig](boost::system::error_code ec) {
    if (ec || gen != generation_) return;
    fire(gen, slot, t_trig);
    schedule_next();
  });
}

void EvalKitDevice::fire(uint64_t gen, std::size_t slot, double t_trig) {
  const ek::Slot s = seq_.slots[slot];
  IqJob job;
  const double window = samples_ / sample_rate();
  job.motion = world_.snapshot(t_trig - 1e-3, t_trig + window + 1e-3);
  job.cond = world_.conditions();
  job.surface = world_.surface(world_.surface_at(job.motion->at(t_trig).pos.x));
  job.tx = s.tx;
  job.rx = s.rx;
  job.odr = odr_;
  job.samples = samples_;
  job.t_trig = t_trig;
  ++pending_;
  const bool last = cycles_left_ && cycle_ >= *cycles_left_ && next_slot_ == 0;
  const auto due = time_.at(t_trig + window + overhead_s() + kDataPathS);
  worker_.submit(std::move(job), [this, gen, slot, s, t_trig, last, due](SynthRecord rec) {
    auto send = [this, gen, slot, s, t_trig, last, due](SynthRecord r) {
      --pending_;
      const double behind =
          std::max(0.0, std::chrono::duration<double>(std::chrono::steady_clock::now() - due).count());
      if (gen == generation_ || stops_due_ > 0) {
        emit(slot, s, t_trig, std::move(r), behind);
        if (last) reply(ek::DoneReply{records_});
      } else {
        lag_.record(behind);  // superseded by a newer !start, or still unsent when "ok stop" went out
      }
      if (pending_ == 0 && stops_due_ > 0) finish_stop();
    };
    const auto leave = due + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(faults_.lag_s));
    if (std::chrono::steady_clock::now() >= leave) {
      ++late_;
      send(std::move(rec));
      return;
    }
    auto t = std::make_shared<boost::asio::steady_timer>(io_, leave);
    t->async_wait([t, send, r = std::move(rec)](boost::system::error_code) mutable { send(std::move(r)); });
  });
}

void EvalKitDevice::emit(std::size_t slot, const ek::Slot& s, double t_trig, SynthRecord rec, double behind_s) {
  lag_.record(behind_s);
  if (faults_.drop_records > 0) {  // lost in the UART, like any overrun
    --faults_.drop_records;
    ++overruns_;
    return;
  }
  // Receiver faults.
  if (s.rx == faults_.no_echo_sensor) {
    // A receiver that hears nothing: its front end's noise floor only (the record's level is
    // lost, not the noise), so SNR-based gating sees no echo. Deterministic per record.
    std::mt19937 rng(static_cast<uint32_t>(records_ * 2654435761u + slot));
    std::normal_distribution<double> noise(0.0, 25.0);
    for (auto& q : rec.iq)
      q = {static_cast<int16_t>(std::lround(noise(rng))), static_cast<int16_t>(std::lround(noise(rng)))};
    rec.detected = false;
  }
  if (s.rx == faults_.saturate_sensor) {
    for (auto& q : rec.iq) {
      const double m = std::hypot(q.i, q.q);
      const double g = m > 0 ? 25000.0 / m : 0.0;
      q = {static_cast<int16_t>(q.q * g), static_cast<int16_t>(q.i * g)};
    }
  }
  if (s.rx == faults_.drift_sensor) {
    const double phi = faults_.drift_rad + faults_.drift_rad_per_s * (t_trig - faults_.drift_t0_s);
    const double c = std::cos(phi), sn = std::sin(phi);
    for (auto& q : rec.iq) {
      const double i = q.i * c - q.q * sn, qq = q.i * sn + q.q * c;
      q = {static_cast<int16_t>(std::clamp(std::lround(qq), -32768L, 32767L)),
           static_cast<int16_t>(std::clamp(std::lround(i), -32768L, 32767L))};
    }
  }
  const int sent = count_ > 0 ? count_ : samples_ - first_;
  const uint64_t t_us = static_cast<uint64_t>(std::llround(std::max(0.0, world_.clock("evalkit").local(t_trig)) * 1e6));
  std::string out;
  if (binary_) {
    ek::BinaryRecord b;
    b.log_id = static_cast<uint8_t>(log_id_);
    b.slot = static_cast<uint8_t>(slot);
    b.tx_id = static_cast<uint8_t>(s.tx);
    b.rx_id = static_cast<uint8_t>(s.rx);
    b.time_us = t_us;
    b.range_q5 = rec.detected ? static_cast<uint32_t>(std::lround(rec.range_m * 32000.0)) : 0xFFFFFFFFu;
    b.amplitude = static_cast<uint16_t>(std::min(65535.0f, rec.peak_lsb));
    b.first = static_cast<uint16_t>(first_);
    b.iq.assign(rec.iq.begin() + first_, rec.iq.begin() + first_ + sent);
    ek::encode_frame(out, b);
  } else {
    protocols::RsRecord r;
    r.log_id = log_id_;
    r.time_s = protocols::rs_kit_time_s(t_us);
    r.tx_id = s.tx;
    r.rx_id = s.rx;
    r.detected = rec.detected;
    r.range_cm = rec.detected ? std::round(rec.range_m * 1000.0) / 10.0 : protocols::kRsNoTargetRangeCm;
    r.amplitude = static_cast<uint32_t>(rec.peak_lsb);
    r.annotation = static_cast<uint32_t>(slot);
    r.iq.assign(rec.iq.begin() + first_, rec.iq.begin() + first_ + sent);
    protocols::rs_write_record(out, r);
  }
  // The real kit's UART drains on its own timeline: what it would have sent while this simulator
  // was late does not count against its buffer (late, not lost). Only a host that stops reading
  // fills it.
  const auto drained = static_cast<std::size_t>(behind_s * pty_.baud() / 10);
  if (pty_.write(std::move(out), kUartBuffer + drained)) {
    ++records_;
  } else {
    ++overruns_;
  }
}

void EvalKitDevice::inject_garbage(std::size_t n) {
  std::string g;
  for (std::size_t i = 0; i < n; ++i) {
    char c = static_cast<char>(garbage_rng_.next() & 0xff);
    if (c == '\n' || c == static_cast<char>(0xA5)) c = 0x01;  // garbage, not a well-formed line end or frame
    g += c;
  }
  g += "\r\n";
  pty_.write(std::move(g));
}

}  // namespace rig::sim
