// The point-level steps of a sweep: the kit's readout window for the height, the set-up, the
// recording and the checks after it (see sweep_runner.hpp for the contract).
#include <cmath>

#include "protocols/crtp.hpp"
#include "protocols/redswallow.hpp"
#include "rig/core/await.hpp"
#include "rig/daemon/sweep_runner.hpp"
#include "sweep_run.hpp"

namespace rig::daemon {
namespace asio = boost::asio;

namespace {

// The longest stretch without a sample on the host's clock between start and end [s]: how late
// the host was (a busy machine, a stalled I/O thread), not whether data was lost.
template <class Samples>
double longest_arrival_gap(const Samples& samples, double start, double end) {
  double gap = 0, prev = start;
  for (const auto& s : samples) {
    gap = std::max(gap, s.host_time_s - prev);
    prev = s.host_time_s;
  }
  return std::max(gap, end - prev);
}

// Records the kit never delivered, from its own trigger timestamps: the kit triggers on an exact
// schedule (one slot gap apart, docs/protocols.md §3.3), so a dropped record (an overrun, a lost
// frame) leaves a hole of whole slots. Late records are not lost ones: arrival times do not enter.
uint64_t lost_kit_records(const std::vector<devices::KitRecord>& pulses, uint32_t slot_gap_us) {
  if (slot_gap_us == 0) return 0;
  uint64_t lost = 0;
  for (std::size_t i = 1; i < pulses.size(); ++i) {
    const double dt = static_cast<double>(pulses[i].time_us) - static_cast<double>(pulses[i - 1].time_us);
    const long slots = std::lround(dt / slot_gap_us);
    if (slots > 1) lost += static_cast<uint64_t>(slots - 1);
  }
  return lost;
}

// The longest gap between consecutive telemetry samples on the drone's own clock [s].
double longest_drone_gap(const std::vector<devices::TelemetrySample>& t) {
  double gap = 0;
  for (std::size_t i = 1; i < t.size(); ++i) gap = std::max(gap, t[i].t_drone_s - t[i - 1].t_drone_s);
  return gap;
}

std::string secs(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", s);
  return b;
}

}  // namespace

// What the recording saw, for the checks after it.
struct SweepRunner::Recorded {
  Status motion = ok_status(), kit_stopped = ok_status();
  double start_s = 0, end_s = 0;            ///< host clock
  uint64_t stand_garbled = 0, kit_bad = 0;  ///< the drivers' counters when the recording began
};

// The readout window for this height: the echo (at 2h/c) and its tail, in a record that ends
// right after it, so the physics (not the link) limits the pair rate.
devices::KitSettings SweepRunner::kit_settings(const sweep::Sweep& sw, double height_m) const {
  devices::KitSettings ks;
  const auto& ps = sw.pulses;
  ks.binary = ps.binary;
  ks.odr_div = sweep::effective_odr_div(ps, height_m);
  const double fs = protocols::kRsNominalFopHz / ks.odr_div;
  const int echo = static_cast<int>(2 * height_m / protocols::kRsSoundSpeedMps * fs);
  if (ps.count > 0 && ps.first == 0) {  // "count" without "first": a window that follows the height
    ks.count = std::min(ps.count, protocols::kRsMaxSamples);
    ks.samples = std::clamp(echo - 12 + ks.count, ks.count, protocols::kRsMaxSamples);
    ks.first = ks.samples - ks.count;
  } else {
    ks.samples = ps.samples;
    ks.first = ps.first;
    ks.count = ps.count;
  }
  return ks;
}

// Kit window for the height, move to the start, supervisor check, motors up and settled.
asio::awaitable<Status> SweepRunner::set_up_point(Run& run, const sweep::PointSpec& p, analysis::PointRecording& rec) {
  auto& kit = dev_.kit();
  const auto& pr = run.sweep.profile;
  const double feed = p.speed_mps * 60000;
  const devices::KitSettings ks = kit_settings(run.sweep, p.height_m);
  if (auto s = co_await await_status([&](auto d) { kit.configure(ks, d); }); !s) co_return s;
  if (abort_) co_return Error{Errc::kCancelled, "aborted"};
  rec.height_m = p.height_m;
  rec.kit_ready_s = dev_.kit_record_latency_s();
  for (auto& si : rec.header.sensors) {
    si.nb_samples = ks.first + (ks.count ? ks.count : ks.samples - ks.first);
    si.first_skipped = ks.first;
    si.range_cm = protocols::rs_range_labels(protocols::rs_max_range_mm(si.nb_samples, si.fop_hz, ks.odr_div),
                                             si.nb_samples, si.first_skipped, 1);
  }
  const double t0 = steady_now_s();
  const double approach = std::min(feed * 2, bench_.stand.max_speed_mps * 60000);
  if (auto s = co_await await_status([&](auto d) { dev_.stand().move_to(pr.x_from_mm, std::nullopt, approach, d); });
      !s)
    co_return s;
  waited_s_ += steady_now_s() - t0;
  if (abort_) co_return Error{Errc::kCancelled, "aborted"};
  if (p.thrust > 0) {
    // A locked supervisor (e-stop, or its watchdog after a lost link) ignores thrust until the
    // drone reboots: the point would silently run with the motors off.
    uint16_t bits = 0;
    const Status sv = co_await await_status([&](auto d) {
      dev_.drone().supervisor_state([&bits, d](Result<uint16_t> r) mutable {
        if (r) bits = *r;
        d(r ? ok_status() : Status(r.error()));
      });
    });
    if (!sv) co_return sv;
    if (bits & protocols::crtp::supervisor::kLocked)
      co_return Error{Errc::kPermanent, "crazyflie: locked by its supervisor (e-stop or watchdog): reboot the drone"};
  }
  if (abort_) co_return Error{Errc::kCancelled, "aborted"};  // never spin up after a stop
  dev_.drone().spin(p.thrust);
  co_await sleep_for(pr.settle_s);
  waited_s_ += pr.settle_s;
  co_return ok_status();
}

// The recording: kit streaming, the static lead (zero-velocity calibration), the legs.
asio::awaitable<Status> SweepRunner::record_point(Run& run, const sweep::PointSpec& p, analysis::PointRecording& rec,
                                                  Recorded& out) {
  const auto& pr = run.sweep.profile;
  dev_.record_into(&rec);
  store_.begin_point(run.id, p);
  if (auto s = co_await await_status([&](auto d) { dev_.start_kit(d); }); !s) {
    dev_.record_into(nullptr);
    co_return s;
  }
  out.start_s = steady_now_s();
  loop_.reset_max();
  out.stand_garbled = dev_.stand().garbled_lines();
  out.kit_bad = dev_.kit().stats().bad_frames + dev_.kit().stats().bad_lines;
  co_await sleep_for(pr.static_s);
  waited_s_ += pr.static_s;
  rec.host_static_end = steady_now_s();
  const double t0 = steady_now_s();
  for (int leg = 0; leg < pr.legs && out.motion && !abort_; ++leg) {
    const double to = leg % 2 == 0 ? pr.x_to_mm : pr.x_from_mm;
    out.motion = co_await await_status([&](auto d) { dev_.stand().move_to(to, std::nullopt, p.speed_mps * 60000, d); });
    bus_.emit("progress",
              {{"run", run.id},
               {"point", p.index},
               {"position", run.current},
               {"points", run.plan.order.size()},
               {"leg", leg + 1},
               {"legs", pr.legs},
               {"eta_s", eta_s(run) - run.plan.point_duration_s[run.current] * (leg + 1) / pr.legs}},
              "rigd", false);
  }
  waited_s_ += steady_now_s() - t0;
  out.end_s = steady_now_s();
  // The stand failed mid-leg: the motors stop now, not after the kit's stop round trip.
  if (!out.motion) dev_.drone().stop_motors();
  out.kit_stopped = co_await await_status([&](auto d) { dev_.kit().stop(d); });
  dev_.record_into(nullptr);
  dev_.drone().stop_motors();
  co_return ok_status();
}

// After the recording: a device that failed, a hole in the raw data or the telemetry, garbage on
// a link, or mocap trouble fails the point with the device and the reason.
Status SweepRunner::check_point(const analysis::PointRecording& rec, const Recorded& r) {
  auto& kit = dev_.kit();
  for (const Health& h : {kit.health(), dev_.stand().health(), dev_.drone().health()}) {
    if (h.level == HealthLevel::kFaulted) return Error{Errc::kDisconnected, h.reason};
  }
  if (!r.kit_stopped) return r.kit_stopped;
  // Holes in the raw data, judged by the devices' own sequence, never by host arrival.
  if (rec.pulses.empty()) return Error{Errc::kTimeout, "evalkit: no records during the point"};
  if (const uint64_t n = lost_kit_records(rec.pulses, kit.timing().min_gap_us); n > 0)
    return Error{Errc::kTransient, "evalkit: " + std::to_string(n) + " records lost (holes in the kit's timestamps)"};
  // A Crazyflie link that dropped out and came back within the point: a hole in the telemetry
  // (optical flow, the onboard estimate) longer than the 0.5 s that counts as a lost link.
  if (rec.telemetry.empty()) return Error{Errc::kDisconnected, "crazyflie: link lost (no telemetry during the point)"};
  if (const double gap = longest_drone_gap(rec.telemetry); gap > 0.5)
    return Error{Errc::kDisconnected,
                 "crazyflie: link lost during the point (telemetry gap of " + secs(gap) + " s on the drone's clock)"};
  if (const uint64_t n = kit.stats().bad_frames + kit.stats().bad_lines - r.kit_bad; n > 0)
    return Error{Errc::kTransient,
                 "evalkit: " + std::to_string(n) + " corrupt records during the point (bad CRC or garbled line)"};
  if (const uint64_t n = dev_.stand().garbled_lines() - r.stand_garbled; n > 0)
    return Error{Errc::kTransient,
                 "stand: " + std::to_string(n) + " garbled lines from the controller during the point"};
  if (dev_.mocap().health().level != HealthLevel::kOk) return Error{Errc::kTransient, dev_.mocap().health().reason};
  return ok_status();
}

asio::awaitable<Status> SweepRunner::run_point(Run& run, const sweep::PointSpec& p, analysis::PointRecording& rec) {
  waited_s_ = 0;
  if (auto s = co_await set_up_point(run, p, rec); !s) co_return s;
  Recorded r;
  const nlohmann::json lag_before = co_await sim_lag();
  if (auto s = co_await record_point(run, p, rec, r); !s) co_return s;
  if (const nlohmann::json lag_after = co_await sim_lag(); sim_) {
    if (lag_before.is_object() && lag_after.is_object()) {
      rec.host.sim_behind = lag_after.value("behind", uint64_t{0}) - lag_before.value("behind", uint64_t{0});
      rec.host.sim_lag = lag_after.value("lag", nlohmann::json::object());
      rec.host.sim_behind_limit_ms = lag_after.value("behind_limit_ms", 0.0);
    } else {
      rec.host.sim_status_unknown = true;  // most likely a starved simulator: not graded
    }
  }
  rec.host.io_stall_max_s = loop_.max_since_reset();
  rec.host.kit_arrival_gap_s = longest_arrival_gap(rec.pulses, r.start_s, r.end_s);
  rec.host.telemetry_arrival_gap_s = longest_arrival_gap(rec.telemetry, r.start_s, r.end_s);
  if (abort_) co_return Error{Errc::kCancelled, "aborted"};
  if (!r.motion) {
    dev_.stand().feed_hold();
    co_return r.motion;
  }
  co_return check_point(rec, r);
}

}  // namespace rig::daemon
