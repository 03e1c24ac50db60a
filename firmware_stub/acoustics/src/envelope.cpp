#include "sim/acoustics/envelope.hpp"

#include <cmath>
#include <numbers>

namespace rig::sim {
namespace {

using cd = std::complex<double>;

// One-pole baseband resonator y[n+1] = e^{pΔ} y[n] + b x[n], b = (e^{pΔ} − 1)/p · (−Re p).
void resonate(std::vector<cd>& x, double f_n, double f_op, double q_m, double dt) {
  const cd p(-std::numbers::pi * f_n / q_m, 2.0 * std::numbers::pi * (f_n - f_op));
  const cd a = std::exp(p * dt);
  const cd b = (a - 1.0) / p * (-p.real());
  cd y = 0;
  for (auto& v : x) {
    const cd in = v;
    v = y;
    y = a * y + b * in;
  }
}

}  // namespace

Envelope::Envelope(const EnvelopeSpec& s) {
  dt_ = 1.0 / (16.0 * s.f_op_hz);
  inv_dt_ = 1.0 / dt_;
  const double burst = s.tx_cycles / s.f_op_hz;
  const auto n = static_cast<std::size_t>(std::ceil((burst + 1.5e-3) / dt_));
  std::vector<cd> x(n);
  for (std::size_t k = 0; k < n; ++k) x[k] = (static_cast<double>(k) * dt_ < burst) ? 1.0 : 0.0;
  resonate(x, s.f_tx_hz, s.f_op_hz, s.q_m, dt_);
  resonate(x, s.f_rx_hz, s.f_op_hz, s.q_m, dt_);
  // CIC / comb: unit-gain moving average over one output period.
  const std::size_t m = static_cast<std::size_t>(16 * s.odr_div);
  std::vector<cd> y(n);
  cd acc = 0;
  for (std::size_t k = 0; k < n; ++k) {
    acc += x[k];
    if (k >= m) acc -= x[k - m];
    y[k] = acc / static_cast<double>(m);
  }
  // Trim the tail once it is negligible: it only costs time in the synthesis loops.
  double peak = 0;
  std::size_t kpeak = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (std::abs(y[k]) > peak) {
      peak = std::abs(y[k]);
      kpeak = k;
    }
  }
  std::size_t last = n;
  while (last > kpeak + 1 && std::abs(y[last - 1]) < 1e-4 * peak) --last;
  e_.reserve(last + 1);
  for (std::size_t k = 0; k < last; ++k) e_.emplace_back(y[k]);
  e_.emplace_back(0.0f);
  peak_ = static_cast<float>(peak);
  peak_t_ = static_cast<double>(kpeak) * dt_;
  ts_ = s.odr_div / s.f_op_hz;
  klen_ = static_cast<std::size_t>(std::ceil(duration_s() / ts_)) + 1;
  kern_.resize(klen_ * kPhases);
  for (int p = 0; p < kPhases; ++p)
    for (std::size_t i = 0; i < klen_; ++i)
      kern_[static_cast<std::size_t>(p) * klen_ + i] = at(static_cast<double>(i) * ts_ - p * ts_ / kPhases);
}

}  // namespace rig::sim
