#pragma once
// Simulated ultrasonic eval kit: two ICU-10201 (A = 0, B = 1) behind batrig's kit firmware,
// speaking protocols/evalkit.hpp on a paced pseudo-terminal (921600 baud by default).
//
// Timing obeys physics: a slot needs its record window (samples / f_s) plus the kit overhead
// (1 ms + SPI readout of the sent samples at 12 MHz) before the next trigger; a faster schedule
// is refused with "#rig err 6", never silently slowed. Data leave as Red Swallow chlog lines
// (text mode, after a ch_log_init header) or as CRC-checked binary frames; both carry only the
// configured readout window. Output beyond the kit's 16 kB UART buffer is dropped and counted as
// an overrun, as a real kit whose host reads too slowly would.
// Threading: I/O thread; synthesis through IqWorker.

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/evalkit.hpp"
#include "sim/devices/iq_worker.hpp"
#include "sim/runtime/lag_meter.hpp"
#include "sim/runtime/pty_endpoint.hpp"
#include "sim/world/world.hpp"

namespace rig::sim {

/// Seconds since the simulator started, on the steady clock (the world's time base).
class SimTime {
 public:
  SimTime() : t0_(std::chrono::steady_clock::now()) {}
  double now() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }
  std::chrono::steady_clock::time_point at(double t) const {
    return t0_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(t));
  }

 private:
  std::chrono::steady_clock::time_point t0_;
};

struct EvalKitFaults {
  int no_echo_sensor = -1;    ///< this receiver hears nothing but noise
  int saturate_sensor = -1;   ///< this receiver clips at full scale
  double lag_s = 0;           ///< records leave this much after they are due: a simulator behind real time
  uint64_t drop_records = 0;  ///< the next N records are lost (an overrun), as a host too slow to read loses them
  /// A receiver whose phase response drifts (its PMUT's resonance moving with temperature or
  /// ageing): every record it receives is rotated by drift_rad + drift_rad_per_s·(t − drift_t0_s),
  /// t the trigger's world time. A fixed calibration's zero-velocity offset then biases the
  /// velocity; a point's own static lead does not see it (docs/health.md §5).
  int drift_sensor = -1;
  double drift_rad = 0, drift_rad_per_s = 0, drift_t0_s = 0;
};

class EvalKitDevice {
 public:
  static constexpr std::size_t kUartBuffer = 16 * 1024;

  EvalKitDevice(boost::asio::io_context& io, World& world, const SimTime& time, IqWorker& worker, std::string link,
                double baud);

  PtyEndpoint& endpoint() { return pty_; }
  EvalKitFaults& faults() { return faults_; }
  /// How late records left against their data-ready instant (+ the kit's data path).
  const LagMeter& lag() const { return lag_; }
  /// Fault injection: raw bytes into the output stream.
  void inject_garbage(std::size_t n);

  // Timing rules (exposed for tests and docs).
  double sample_rate() const;
  double overhead_s() const;
  double min_gap_s() const;

 private:
  void on_bytes(std::string_view b);
  void on_line(std::string_view line);
  void reply(const protocols::evalkit::Reply& r);
  void send_line(std::string s);
  std::optional<std::string> check_timing(const protocols::evalkit::Sequence& s,
                                          std::optional<uint32_t> period_us) const;
  void start(std::optional<uint32_t> count, std::optional<uint32_t> period_us, bool once);
  void stop();
  void finish_stop();
  void schedule_next();
  void fire(uint64_t generation, std::size_t slot, double t_trig);
  /// `behind_s`: how late the simulator emits this record (synthesis fell behind real time).
  void emit(std::size_t slot, const protocols::evalkit::Slot& s, double t_trig, SynthRecord rec, double behind_s);
  void write_header();

  boost::asio::io_context& io_;
  World& world_;
  const SimTime& time_;
  IqWorker& worker_;
  PtyEndpoint pty_;
  boost::asio::steady_timer timer_;
  std::string line_;
  bool discarding_ = false;
  EvalKitFaults faults_;
  Rng garbage_rng_{99};

  // Configuration.
  int odr_ = 2, samples_ = protocols::kRsMaxSamples, first_ = 0, count_ = 0, tx_cycles_ = 40;
  bool pretrig_ = false, binary_ = false;
  protocols::evalkit::Sequence seq_{{{0, 1, 0}, {1, 0, 0}}};

  // Streaming state.
  bool running_ = false;
  uint64_t generation_ = 0;
  std::optional<uint64_t> cycles_left_;
  double period_s_ = 0, cycle_t0_ = 0;
  std::size_t next_slot_ = 0;
  uint64_t cycle_ = 0;
  uint32_t log_id_ = 0;
  uint64_t records_ = 0, overruns_ = 0, pending_ = 0, late_ = 0;  // late: synthesis outran kDataPathS
  int stops_due_ = 0;  ///< stopped; records already triggered still leave, then one "ok stop" per !stop
  boost::asio::steady_timer flush_timer_;
  LagMeter lag_;
};

}  // namespace rig::sim
