#pragma once
// Two-way ultrasonic velocity estimator (docs/physics.md §3). Records from the eval kit go in, in the
// order the kit produced them; every B→A record yields one Estimate carrying both methods:
//
//  * paper:  phase of each record at its magnitude peak, Δφ = φ_AB − φ_BA over the sequential
//            pair, the paper's quadratic formula, |v| > 2 m/s rejected (its only outlier test).
//  * batrig: C = Σ_W z_AB·conj(z_BA) over the echo window W (|z_AB||z_BA| ≥ 25 % of peak),
//            coherence ρ = |C|/√(Σ|z_AB|²Σ|z_BA|²) as quality, interleaved A→B/B→A/A→B when the
//            stream allows (cancels linear common-mode drift), exact inversion, zero-velocity
//            calibration, gyro compensation v += ω·h, outlier rejection on ρ, SNR, echo-index
//            mismatch, saturation and speed; then optional median-3 and a Kalman filter (filter.hpp).
//
// Every estimate is stamped at the instant it represents (kit clock): the midpoint of the two
// flights for a sequential pair, the B→A flight for an interleaved triple.
// Threading: one estimator per stream, used from one thread. No I/O. push() never throws on bad
// data; a record it cannot use is counted in stats() and, where it ends a pair, yields an
// Estimate with a reject reason.

#include <cmath>
#include <complex>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "protocols/redswallow.hpp"

namespace rig::analysis {

using cf = std::complex<float>;

enum class Reject : uint8_t {
  kNone = 0,
  kNoEcho,     ///< no echo above threshold in both records after the gate
  kSaturated,  ///< a sample in the echo window at full scale
  kLowSnr,
  kLowCoherence,
  kIndexMismatch,  ///< magnitude peaks of the two records too far apart
  kOverSpeed,      ///< |v| above max_speed (wrapped phase or gross error)
  kNoRoot,         ///< paper formula: no real root
  kInnovation,     ///< filter: innovation beyond the gate
  kCalibrating,    ///< inside the zero-velocity calibration segment
};
const char* to_string(Reject r);

struct EchoConfig {
  double gate_s = 1.0e-3;      ///< skip ringdown, crosstalk and direct path
  double min_height_m = 0.10;  ///< also gate at 2·h_min/c
  double max_height_m = 5.0;
  double detect_fraction = 0.3;   ///< first local max of |z_AB||z_BA| ≥ this × the record max
  double window_fraction = 0.25;  ///< W: |z_AB||z_BA| ≥ this × peak
  double min_snr_db = 10.0;       ///< echo power over the median (noise) power, mean of A and B
  double max_index_mismatch = 3;  ///< samples between the two records' energy centroids
  double saturation_lsb = 24500;
};

struct EstimatorConfig {
  int sensor_a = 0, sensor_b = 1;
  double baseline_m = 0.038;
  double phase_sign = +1.0;           ///< s in docs/physics.md §1.1; +1 matches batrig's simulator
  double fop_a_hz = 0, fop_b_hz = 0;  ///< 0: from the log header
  int odr_div = 0;                    ///< 0: from the header's range labels, else 2
  double temperature_c = 20.0, humidity_pct = 50.0;
  double echo_peak_delay_s = 0.235e-3;  ///< echo peak after arrival (burst + filter), for TOF
  EchoConfig echo;
  double max_speed_mps = 2.0;
  double min_coherence = 0.8;
  bool interleave = true;
  bool exact_inversion = true;                            ///< else the linear formula
  double calib_static_s = 1.0;                            ///< leading static segment for φ0; 0 disables
  std::optional<double> phi0_batrig_rad, phi0_paper_rad;  ///< fixed calibration instead
  bool gyro_compensation = true;
  double com_above_sensors_m = 0.015;  ///< lever arm: h_CoM = h_echo + this
};

struct Estimate {
  uint64_t index = 0;   ///< ordinal of the B→A record in the stream
  double t_s = 0;       ///< epoch, kit clock
  double tof_s = 0;     ///< A→B time of flight from the echo peak
  double height_m = 0;  ///< sensor height from the echo
  double snr_db = 0;
  double coherence = 0;                 ///< ρ, batrig's quality score (0..1)
  double phase_a = NAN, phase_b = NAN;  ///< received phase at the echo peak, A→B and B→A [rad] (the paper's Φ)
  double v_paper = NAN;                 ///< paper method
  Reject paper_reject = Reject::kNone;
  double v_raw = NAN;  ///< batrig per pair (calibrated, inverted, gyro-compensated)
  double v = NAN;      ///< batrig after smoothing/fusion (= v_raw until filter.hpp runs)
  Reject reject = Reject::kNone;
  bool interleaved = false;
  bool accepted() const { return reject == Reject::kNone; }
  bool paper_accepted() const { return paper_reject == Reject::kNone; }
};

struct EstimatorStats {
  uint64_t records = 0, used = 0, ignored_other_sensors = 0, too_short = 0, estimates = 0;
};

/// Gyro rate about the axis perpendicular to the baseline at time t (kit clock) [rad/s].
using GyroLookup = std::function<std::optional<double>(double t)>;

class VelocityEstimator {
 public:
  /// `header` supplies f_op per sensor and the ODR (from the range labels) unless configured.
  /// Throws std::invalid_argument when A or B is not in a non-empty header, or the config is
  /// unusable (names the problem).
  VelocityEstimator(EstimatorConfig cfg, const protocols::RsHeader& header);

  void set_gyro(GyroLookup g) { gyro_ = std::move(g); }

  /// Feeds one record; appends the estimates that became final (calibration buffers the first
  /// calib_static_s seconds, an interleaved estimate waits for the next A→B).
  void push(const protocols::RsRecord& r, std::vector<Estimate>& out);
  /// End of stream: flushes what is still pending.
  void finish(std::vector<Estimate>& out);

  const EstimatorStats& stats() const { return stats_; }
  double sample_rate_hz() const { return fs_; }
  double speed_of_sound() const { return c_; }
  double carrier_hz() const { return f_; }
  std::optional<double> phi0_batrig() const { return phi0_b_; }
  std::optional<double> phi0_paper() const { return phi0_p_; }

 private:
  struct Rec {
    double t = 0;
    int first = 0;  // index of z[0] in the full record (windowed readout)
    uint64_t ordinal = 0;
    std::vector<cf> z;
  };
  struct Measured;
  void on_ba(std::vector<Estimate>& out, bool final_ab_known);
  Measured measure(const Rec& ab, const Rec& ba) const;
  void emit(Estimate e, double dphi_b, double dphi_p, std::vector<Estimate>& out);
  void finalize(Estimate& e, double dphi_b, double dphi_p) const;
  void calibrate_and_flush(std::vector<Estimate>& out);

  EstimatorConfig cfg_;
  protocols::RsHeader header_;
  double fs_ = 0, f_ = 0, c_ = 0;
  GyroLookup gyro_;
  std::optional<Rec> ab_prev_, ba_pending_, ab_next_;
  mutable std::vector<float> power_;  // scratch for find_echo
  std::optional<double> phi0_b_, phi0_p_;
  double t_first_ = NAN;
  struct Pending {
    Estimate e;
    double dphi_b, dphi_p;
  };
  std::vector<Pending> calib_;
  EstimatorStats stats_;
  uint64_t ba_count_ = 0;
};

/// Echo window on a record pair (exposed for tests and for rigd's windowed readout planning).
struct EchoWindow {
  bool found = false;
  int k_lo = 0, k_peak = 0, k_hi = 0;  ///< inclusive window, peak of the product
  int k_peak_a = 0, k_peak_b = 0;      ///< each record's own magnitude peak within the window
  double centroid_offset = 0;          ///< energy centroid of A→B minus B→A [samples]
  double snr_db = 0;
  bool saturated = false;
};
/// `first` is the record's first sample index in the full record (windowed readout); the
/// returned indices are positions in the given vectors.
EchoWindow find_echo(const std::vector<cf>& ab, const std::vector<cf>& ba, double fs, double c, const EchoConfig& cfg,
                     std::vector<float>& scratch, int first = 0);

/// C = Σ_{k∈[lo,hi]} a[k]·conj(b[k]); returns arg C and ρ.
struct CoherentPhase {
  double dphi = 0, coherence = 0;
};
CoherentPhase coherent_phase(const std::vector<cf>& a, const std::vector<cf>& b, int lo, int hi);

/// Decodes Q-first int16 samples to z = I + jQ.
void decode_iq(const std::vector<protocols::IqSample>& iq, std::vector<cf>& z);

}  // namespace rig::analysis
