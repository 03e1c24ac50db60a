#include "diffuse.hpp"

namespace rig::sim {

// Each scatterer's echo is E(t − τ_i)·g_i·w_i·e^{−j2πfτ_i}. The phase is exact per scatterer; the
// envelope position is binned on T_s/4 (linear split between two bins) and the bins are
// convolved with the polyphase kernel E_p[m] = E(m·T_s − p·T_s/4) once per output sample.
std::size_t add_diffuse(ScatterField& field, const Envelope& env, const DiffuseSpec& d,
                        std::vector<std::complex<float>>& bins, std::complex<float>* out) {
  using cf = std::complex<float>;
  constexpr int kP = Envelope::kPhases;
  const std::size_t m_len = env.kernel_len();
  const double ts = env.sample_period(), delta = ts / kP;
  // Bin q·P + p holds delay t_base + (q·P + p)·δ; out[k] needs q ∈ [k, k + M).
  const double t_base = d.t_first - static_cast<double>(m_len - 1) * ts;
  const std::size_t nq = static_cast<std::size_t>(d.n_out) + m_len + 1;
  bins.assign(nq * kP, cf{});
  const double t_max = d.t_first + (d.n_out - 1) * ts;
  const double beta = d.alpha * std::numbers::ln10 / 20;
  const double absorb_nom = std::exp(-beta * d.l_nom);
  const double peak = env.peak_time_s();
  const Vec3 ctr = (d.trx.p + d.ttx.p) * 0.5;
  const double inv_c = 1.0 / d.c;
  std::size_t used = 0;
  field.for_each_near(ctr.x, ctr.y, d.radius, [&](const Scatterer& s) {
    const Vec3 sp{s.x, s.y, 0.0};
    // Static geometry first, to cull by the record window and to time the reception.
    const double r1s = (sp - d.ttx.p).norm(), r2s = (sp - d.trx.p).norm();
    const double tau0 = (r1s + r2s) * inv_c;
    if (tau0 + d.shift < t_base || tau0 + d.shift > t_max) return;
    // Exact event solving around the reception of this scatterer's echo peak: receiver at t_r,
    // floor at t_s = t_r − r2/c, transmitter at t_e = t_s − r1/c (two iterations: the error is
    // (v/c)² of the path, nanometres).
    const double t_r = d.t_trig + tau0 + peak;
    const Vec3 xr = d.trx.at(t_r);
    const double r2 = (xr - sp).norm();
    const double t_s = t_r - r2 * inv_c;
    Vec3 xt = d.ttx.at(t_s - r1s * inv_c);
    double r1 = (sp - xt).norm();
    xt = d.ttx.at(t_s - r1 * inv_c);
    r1 = (sp - xt).norm();
    const double tau = (r1 + r2) * inv_c + d.shift;
    const double u = (tau - t_base) / delta;
    if (u < 0 || u >= static_cast<double>(nq * kP - 1)) return;
    double obl = (xt.z / r1) * (xr.z / r2);
    if (d.obliquity_exponent != 1.0) obl = std::pow(obl, d.obliquity_exponent);
    // Absorption 10^(−α·L/20) = e^{−βL}, expanded around the nominal path (|βΔL| < 0.2).
    const double x = -beta * (r1 + r2 - d.l_nom);
    const double absorb = absorb_nom * (1 + x * (1 + x * (0.5 + x * (1.0 / 6))));
    const cf a = static_cast<float>(d.gain * obl / (r1 * r2) * absorb) * s.g * carrier(d.f_tx, tau);
    const auto j = static_cast<std::size_t>(u);
    const float fr = static_cast<float>(u - static_cast<double>(j));
    // Planar layout: plane p holds bins q·P + p at index p·nq + q.
    bins[(j % kP) * nq + j / kP] += (1.0f - fr) * a;
    bins[((j + 1) % kP) * nq + (j + 1) / kP] += fr * a;
    ++used;
  });
  // out[k] += Σ_p Σ_q bins_p[k + q]·E_p[M − 1 − q], as axpy sweeps over k (vectorisable
  // without reassociating a reduction), in split real/imaginary arrays.
  const auto n = static_cast<std::size_t>(d.n_out);
  std::vector<float> br(nq), bi(nq), orr(n, 0.0f), oi(n, 0.0f);
  for (int p = 0; p < kP; ++p) {
    const cf* plane = &bins[static_cast<std::size_t>(p) * nq];
    for (std::size_t q = 0; q < nq; ++q) {
      br[q] = plane[q].real();
      bi[q] = plane[q].imag();
    }
    const cf* e = env.kernel(p);
    for (std::size_t q = 0; q < m_len; ++q) {
      const float er = e[m_len - 1 - q].real(), ei = e[m_len - 1 - q].imag();
      if (er == 0.0f && ei == 0.0f) continue;
      const float* xr = br.data() + q;
      const float* xi = bi.data() + q;
      for (std::size_t k = 0; k < n; ++k) {
        orr[k] += xr[k] * er - xi[k] * ei;
        oi[k] += xr[k] * ei + xi[k] * er;
      }
    }
  }
  for (std::size_t k = 0; k < n; ++k) out[k] += cf(orr[k], oi[k]);
  return used;
}

}  // namespace rig::sim
