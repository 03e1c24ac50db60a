#pragma once
// The simulated eval kit: batrig's kit firmware (firmware_stub/evalkit, the C code a lab flashes
// onto the board) running against two simulated ICU-10201 (A = 0, B = 1), speaking
// protocols/evalkit.hpp on a paced pseudo-terminal (921600 baud by default). This class is the
// board glue only: it gives the firmware its seam (kitfw/board.h), no protocol of its own.
//
//  * Sensors: a trigger from the firmware becomes an IQ synthesis (IqWorker) of the receiver's
//    record at the trigger's world time; its data-ready reaches the firmware once the record
//    window, the kit overhead and the kit's data path (4 ms) have passed, in trigger order.
//    Faults (no echo, saturation, phase drift, lost readouts) act on the simulated sensors.
//  * Timer: the kit's microsecond clock (the world's evalkit clock, offset and drift) and the
//    firmware's one wake-up. While a wake-up is overdue the firmware sees the time it asked for,
//    as a hardware compare interrupt would deliver it, so a busy host makes records late, never
//    moves a trigger.
//  * UART: the firmware's TX ring drains into the pty at the line rate.
// Threading: I/O thread; synthesis through IqWorker.

#include <chrono>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "kitfw/kit.h"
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
  EvalKitDevice(boost::asio::io_context& io, World& world, const SimTime& time, IqWorker& worker, std::string link,
                double baud);
  ~EvalKitDevice();

  PtyEndpoint& endpoint() { return pty_; }
  EvalKitFaults& faults() { return faults_; }
  /// How late records left against their data-ready instant (+ the kit's data path).
  const LagMeter& lag() const { return lag_; }
  /// Fault injection: raw bytes into the output stream (between two lines).
  void inject_garbage(std::size_t n);

 private:
  struct Sensor {
    uint8_t odr = 2;
    uint16_t samples = EVALKIT_MAX_SAMPLES;
    kit_ch_mode_t mode = KIT_CH_MODE_IDLE;
    std::optional<SynthRecord> last;  ///< the last measurement, as the sensor holds it
    bool readout_fails = false;       ///< drop-records: this readout is lost
  };
  struct Done {  ///< a synthesised record waiting for its data-ready instant
    uint8_t rx;
    double t_trig;
    SynthRecord rec;
    std::chrono::steady_clock::time_point due;    ///< its data-ready instant
    std::chrono::steady_clock::time_point leave;  ///< due, or later with the lag fault
    bool ready = false;                           ///< synthesis finished
  };

  static kit_board_t board_for(EvalKitDevice* self, double baud, uint16_t tx_cycles);
  void on_bytes(std::string_view b);
  void poll();
  uint64_t now_us();
  void wake_at(uint64_t t_us);
  double world_time_of(uint64_t kit_us) const;
  void trigger();
  void synthesise(uint8_t tx, uint8_t rx, double t_trig);
  void deliver();
  void apply_faults(uint8_t rx, double t_trig, SynthRecord& rec);
  void drain();

  boost::asio::io_context& io_;
  World& world_;
  const SimTime& time_;
  IqWorker& worker_;
  PtyEndpoint pty_;
  boost::asio::steady_timer wake_timer_, deliver_timer_, drain_timer_;
  EvalKitFaults faults_;
  Rng garbage_rng_{99};
  std::string garbage_;  ///< injected at the next line boundary
  bool at_line_start_ = true, draining_ = false;
  std::array<Sensor, KIT_MAX_SENSORS> sensors_{};
  std::deque<Done> done_;
  uint64_t alarm_us_ = UINT64_MAX;
  uint64_t records_seen_ = 0;
  kit_board_t board_;
  std::unique_ptr<kit_t> kit_;  ///< the firmware's state (about 45 kB, static on the board)
  LagMeter lag_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::sim
