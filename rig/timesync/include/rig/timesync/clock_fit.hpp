#pragma once
// Device clock → host clock (docs/protocols.md §5): each sample pairs a device timestamp d (when the
// device says the event happened) with the host's arrival time h. Transport delay is never
// negative, so h ≥ offset + (1 + drift)·d + min_delay, and the fastest samples lie on the lower
// envelope. The fit is the supporting line of the lower convex hull that minimises the summed
// residuals (the linear-programming minimum-delay estimator): robust to queueing spikes, exact
// for a constant minimum delay. Weighted by delay: a first fit ranks the samples by residual, and
// the fit is repeated on the least-delayed ones (those within max(keep_within_s, the median)), so
// a stretch where the host was late (a busy machine, a stalled reader) neither tilts the drift nor
// counts as jitter. Residuals (≥ 0) of the samples used measure the delay jitter; a fit with too
// few samples, a large residual RMS or an impossible drift is flagged poor. Pure computation, any
// thread.

#include <cstddef>
#include <map>
#include <vector>

namespace rig::timesync {

struct ClockFit {
  double offset_s = 0;        ///< h ≈ offset + (1 + drift)·d (includes the minimum transport delay)
  double drift = 0;           ///< fractional rate error (ppm × 1e-6)
  double residual_rms_s = 0;  ///< over the samples the fit rests on (`used`)
  double residual_max_s = 0;  ///< over all samples: the longest delay seen
  std::size_t n = 0, used = 0;
  bool poor = true;
  double to_host(double d) const { return offset_s + (1 + drift) * d; }
};

struct FitOptions {
  std::size_t min_samples = 20;
  double max_residual_rms_s = 0.005;
  double keep_within_s = 0.002;  ///< samples this close to the first fit are always used
  double max_drift = 1e-3;       ///< 1000 ppm: crystal clocks drift ±100 ppm; beyond this the fit is wrong
};

ClockFit fit_min_delay(const std::vector<double>& device_s, const std::vector<double>& host_s,
                       const FitOptions& opt = {});

/// Continuous tracking with bounded memory: keeps, per `bucket_s` of device time, the sample with
/// the smallest delay, over the last `window_s`; fit() runs the minimum-delay fit on those. Feeding
/// every sample of a whole run costs O(window/bucket) memory, and the drift gets more precise as
/// the run goes on. Not thread-safe.
class ClockTracker {
 public:
  explicit ClockTracker(double bucket_s = 0.25, double window_s = 600) : bucket_(bucket_s), window_(window_s) {}
  void add(double device_s, double host_s);
  ClockFit fit(const FitOptions& opt = {}) const;
  std::size_t buckets() const { return min_.size(); }

 private:
  double bucket_, window_;
  std::map<long, std::pair<double, double>> min_;  // bucket → (device, host) with the least delay
};

}  // namespace rig::timesync
