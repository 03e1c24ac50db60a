#pragma once
// Baseband transducer envelope E_tx,rx(t) (docs/physics.md §2.2): a rectangular drive of N_tx cycles,
// the TX PMUT and the RX PMUT as one-pole resonators (zero-order hold, unit DC gain), then the
// receiver's CIC/boxcar over one output period. Built once per (tx, rx, ODR) and read by linear
// interpolation. E_AB = E_BA (the cascade commutes), as reciprocity requires.
// Units: seconds, Hz; E is dimensionless with unit gain for a long burst at resonance.

#include <complex>
#include <vector>

namespace rig::sim {

struct EnvelopeSpec {
  double f_op_hz = 175e3;  ///< demodulation frequency
  double f_tx_hz = 175e3;  ///< TX PMUT resonance
  double f_rx_hz = 175e3;  ///< RX PMUT resonance
  double q_m = 15.0;
  int tx_cycles = 40;
  int odr_div = 2;  ///< output rate f_op / odr_div (boxcar of 16·odr_div fine samples)
};

class Envelope {
 public:
  explicit Envelope(const EnvelopeSpec& spec);

  /// E(t) for t in seconds after the start of the drive; 0 outside the support.
  std::complex<float> at(double t) const {
    const double u = t * inv_dt_;
    if (!(u >= 0.0)) return {};
    const auto n = static_cast<std::size_t>(u);
    if (n + 1 >= e_.size()) return {};
    const float f = static_cast<float>(u - static_cast<double>(n));
    return e_[n] + f * (e_[n + 1] - e_[n]);
  }
  double duration_s() const { return static_cast<double>(e_.size()) * dt_; }
  double dt() const { return dt_; }
  double peak_time_s() const { return peak_t_; }
  float peak_magnitude() const { return peak_; }
  const std::vector<std::complex<float>>& samples() const { return e_; }

  /// Polyphase kernel for convolving delay bins with E at the output rate: phase p ∈ [0, kPhases)
  /// holds E(m·T_s − p·T_s/kPhases) for m ∈ [0, kernel_len()). T_s = odr_div / f_op.
  static constexpr int kPhases = 4;
  const std::complex<float>* kernel(int p) const { return &kern_[static_cast<std::size_t>(p) * klen_]; }
  std::size_t kernel_len() const { return klen_; }
  double sample_period() const { return ts_; }

 private:
  std::vector<std::complex<float>> e_, kern_;
  std::size_t klen_ = 0;
  double ts_ = 0;
  double dt_ = 0, inv_dt_ = 0, peak_t_ = 0;
  float peak_ = 0;
};

}  // namespace rig::sim
