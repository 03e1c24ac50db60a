#include "rig/analysis/estimator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rig/analysis/velocity_formulas.hpp"

namespace rig::analysis {
namespace {
constexpr double kMaxPairGapS = 0.05;  // records farther apart than this are not paired
}

const char* to_string(Reject r) {
  switch (r) {
    case Reject::kNone:
      return "";
    case Reject::kNoEcho:
      return "no_echo";
    case Reject::kSaturated:
      return "saturated";
    case Reject::kLowSnr:
      return "low_snr";
    case Reject::kLowCoherence:
      return "low_coherence";
    case Reject::kIndexMismatch:
      return "index_mismatch";
    case Reject::kOverSpeed:
      return "over_speed";
    case Reject::kNoRoot:
      return "no_root";
    case Reject::kInnovation:
      return "innovation";
    case Reject::kCalibrating:
      return "calibrating";
  }
  return "?";
}

void decode_iq(const std::vector<protocols::IqSample>& iq, std::vector<cf>& z) {
  z.resize(iq.size());
  for (std::size_t k = 0; k < iq.size(); ++k) z[k] = cf(static_cast<float>(iq[k].i), static_cast<float>(iq[k].q));
}

EchoWindow find_echo(const std::vector<cf>& ab, const std::vector<cf>& ba, double fs, double c, const EchoConfig& cfg,
                     std::vector<float>& p, int first) {
  EchoWindow w;
  const int n = static_cast<int>(std::min(ab.size(), ba.size()));
  const int k0 =
      std::max(0, std::max(static_cast<int>(cfg.gate_s * fs), static_cast<int>(2 * cfg.min_height_m / c * fs)) - first);
  const int k1 = std::min(n - 1, static_cast<int>(2 * cfg.max_height_m / c * fs) + 1 - first);
  if (k1 - k0 < 4) return w;
  // Power product |z_AB|²|z_BA|², smoothed over three samples against noise wiggles.
  p.assign(static_cast<std::size_t>(n), 0.0f);
  for (int k = k0; k <= k1; ++k)
    p[static_cast<std::size_t>(k)] =
        std::norm(ab[static_cast<std::size_t>(k)]) * std::norm(ba[static_cast<std::size_t>(k)]);
  float pmax = 0;
  for (int k = k0; k <= k1; ++k) pmax = std::max(pmax, p[static_cast<std::size_t>(k)]);
  if (!(pmax > 0)) return w;
  // Noise floor: median product over the gated part (the echo is a small fraction of it).
  std::vector<float> tmp(p.begin() + k0, p.begin() + k1 + 1);
  auto mid = tmp.begin() + static_cast<std::ptrdiff_t>(tmp.size() / 2);
  std::nth_element(tmp.begin(), mid, tmp.end());
  const double floor = std::max(1e-12, static_cast<double>(*mid));
  // The product is amplitude⁴: a power SNR of x dB is 2x dB in the product.
  const double snr_lin = std::pow(10.0, 2.0 * cfg.min_snr_db / 10.0);
  const double thr = std::max(cfg.detect_fraction * cfg.detect_fraction * pmax, snr_lin * floor);
  auto sm = [&](int k) {
    const auto i = static_cast<std::size_t>(k);
    return (k > k0 ? p[i - 1] : p[i]) + 2 * p[i] + (k < k1 ? p[i + 1] : p[i]);
  };
  int kp = -1;
  for (int k = k0; k <= k1; ++k) {
    if (sm(k) / 4 < thr) continue;
    // Climb to the local maximum of this first echo.
    kp = k;
    while (kp < k1 && sm(kp + 1) >= sm(kp)) ++kp;
    break;
  }
  if (kp < 0) return w;
  const float ppk = p[static_cast<std::size_t>(kp)];
  const float lim = static_cast<float>(cfg.window_fraction * cfg.window_fraction) * ppk;  // power
  int lo = kp, hi = kp;
  while (lo > k0 && p[static_cast<std::size_t>(lo - 1)] >= lim) --lo;
  while (hi < k1 && p[static_cast<std::size_t>(hi + 1)] >= lim) ++hi;
  w.found = true;
  w.k_lo = lo;
  w.k_hi = hi;
  w.k_peak = kp;
  w.snr_db = 5.0 * std::log10(static_cast<double>(ppk) / floor);  // mean power SNR of the two
  float ma = -1, mb = -1;
  double ca = 0, cb = 0, sa = 0, sb = 0;
  const float sat2 = static_cast<float>(cfg.saturation_lsb * cfg.saturation_lsb);
  for (int k = lo; k <= hi; ++k) {
    const float a = std::norm(ab[static_cast<std::size_t>(k)]), b = std::norm(ba[static_cast<std::size_t>(k)]);
    if (a > ma) ma = a, w.k_peak_a = k;
    if (b > mb) mb = b, w.k_peak_b = k;
    ca += a * k;
    sa += a;
    cb += b * k;
    sb += b;
    if (a >= sat2 || b >= sat2) w.saturated = true;
  }
  // The burst gives a flat-topped echo, so compare energy centroids, not noisy argmaxes.
  w.centroid_offset = (sa > 0 && sb > 0) ? ca / sa - cb / sb : 0.0;
  return w;
}

CoherentPhase coherent_phase(const std::vector<cf>& a, const std::vector<cf>& b, int lo, int hi) {
  std::complex<double> acc = 0;
  double ea = 0, eb = 0;
  for (int k = lo; k <= hi; ++k) {
    const auto i = static_cast<std::size_t>(k);
    acc += std::complex<double>(a[i] * std::conj(b[i]));
    ea += std::norm(a[i]);
    eb += std::norm(b[i]);
  }
  CoherentPhase r;
  r.dphi = std::arg(acc);
  r.coherence = (ea > 0 && eb > 0) ? std::abs(acc) / std::sqrt(ea * eb) : 0.0;
  return r;
}

VelocityEstimator::VelocityEstimator(EstimatorConfig cfg, const protocols::RsHeader& header)
    : cfg_(std::move(cfg)), header_(header) {
  if (!(cfg_.baseline_m > 0)) throw std::invalid_argument("baseline must be > 0");
  if (cfg_.sensor_a == cfg_.sensor_b) throw std::invalid_argument("sensors A and B must differ");
  if (cfg_.phase_sign != 1.0 && cfg_.phase_sign != -1.0) throw std::invalid_argument("phase sign must be +1 or -1");
  const auto* sa = header.sensor(cfg_.sensor_a);
  const auto* sb = header.sensor(cfg_.sensor_b);
  auto ids = [&] {
    std::string s;
    for (const auto& x : header.sensors) s += (s.empty() ? "" : ", ") + std::to_string(x.id);
    return s.empty() ? std::string("none") : s;
  };
  if (!header.sensors.empty() && (!sa || !sb)) {
    throw std::invalid_argument("sensor id " + std::to_string(!sa ? cfg_.sensor_a : cfg_.sensor_b) +
                                " is not in the log header (it lists sensors " + ids() + ")");
  }
  double fa = cfg_.fop_a_hz > 0 ? cfg_.fop_a_hz : (sa ? sa->fop_hz : 0.0);
  double fb = cfg_.fop_b_hz > 0 ? cfg_.fop_b_hz : (sb ? sb->fop_hz : 0.0);
  if (!(fa > 0) || !(fb > 0))
    throw std::invalid_argument(
        "no operating frequency for the sensors: the log header has no 'Sensors FOP' and none was given");
  f_ = 0.5 * (fa + fb);
  int odr = cfg_.odr_div;
  if (odr == 0 && sa && sa->range_cm.size() >= 2) {
    // Range labels step by 343 m/s / (2·f_s) per sample (SonicLib's conversion).
    const auto& l = sa->range_cm;
    const double step_cm = (l.back() - l.front()) / static_cast<double>(l.size() - 1) / header.decimation;
    const double fs_est = 343.0 * 100.0 / (2.0 * step_cm);
    const double n = fa / fs_est;
    for (int cand : {2, 4, 8, 16, 32})
      if (std::abs(n - cand) < 0.15 * cand) odr = cand;
  }
  if (odr == 0) odr = 2;
  fs_ = fa / odr;
  c_ = speed_of_sound_estimate(cfg_.temperature_c, cfg_.humidity_pct);
  if (cfg_.phi0_batrig_rad) phi0_b_ = cfg_.phi0_batrig_rad;
  if (cfg_.phi0_paper_rad) phi0_p_ = cfg_.phi0_paper_rad;
  if (cfg_.calib_static_s <= 0 && !phi0_b_) phi0_b_ = 0.0;
  if (cfg_.calib_static_s <= 0 && !phi0_p_) phi0_p_ = 0.0;
}

struct VelocityEstimator::Measured {
  EchoWindow w;
  CoherentPhase coh;
  double dphi_paper = 0;
  double phase_a = 0, phase_b = 0;
};

VelocityEstimator::Measured VelocityEstimator::measure(const Rec& ab, const Rec& ba) const {
  Measured m;
  m.w = find_echo(ab.z, ba.z, fs_, c_, cfg_.echo, power_, ab.first);
  if (!m.w.found) return m;
  m.coh = coherent_phase(ab.z, ba.z, m.w.k_lo, m.w.k_hi);
  const auto za = std::complex<double>(ab.z[static_cast<std::size_t>(m.w.k_peak_a)]);
  const auto zb = std::complex<double>(ba.z[static_cast<std::size_t>(m.w.k_peak_b)]);
  m.phase_a = std::arg(za);
  m.phase_b = std::arg(zb);
  m.dphi_paper = std::arg(za * std::conj(zb));
  return m;
}

void VelocityEstimator::push(const protocols::RsRecord& r, std::vector<Estimate>& out) {
  ++stats_.records;
  const bool is_ab = r.tx_id == cfg_.sensor_a && r.rx_id == cfg_.sensor_b;
  const bool is_ba = r.tx_id == cfg_.sensor_b && r.rx_id == cfg_.sensor_a;
  if (!is_ab && !is_ba) {
    ++stats_.ignored_other_sensors;
    return;
  }
  if (r.iq.size() < 8) {
    ++stats_.too_short;
    return;
  }
  ++stats_.used;
  if (std::isnan(t_first_)) t_first_ = r.time_s;
  Rec rec{r.time_s, 0, 0, {}};
  if (const auto* si = header_.sensor(r.rx_id)) rec.first = si->first_skipped;
  decode_iq(r.iq, rec.z);
  if (is_ab) {
    if (ba_pending_) {
      ab_next_ = std::move(rec);
      on_ba(out, true);
      ab_prev_ = std::move(ab_next_);
      ab_next_.reset();
    } else {
      ab_prev_ = std::move(rec);
    }
    return;
  }
  // B→A: a pending one that never got its second A→B is finished as a sequential pair.
  if (ba_pending_) on_ba(out, false);
  rec.ordinal = ba_count_++;
  if (!ab_prev_ || rec.t - ab_prev_->t > kMaxPairGapS || ab_prev_->z.size() != rec.z.size() ||
      ab_prev_->first != rec.first) {
    ++stats_.too_short;
    return;
  }
  ba_pending_ = std::move(rec);
  if (!cfg_.interleave) on_ba(out, false);
}

void VelocityEstimator::finish(std::vector<Estimate>& out) {
  if (ba_pending_) on_ba(out, false);
  if (!calib_.empty()) calibrate_and_flush(out);
}

void VelocityEstimator::on_ba(std::vector<Estimate>& out, bool have_next) {
  const Rec& ba = *ba_pending_;
  const Rec& ab = *ab_prev_;
  const Measured m = measure(ab, ba);
  Estimate e;
  e.index = ba.ordinal;
  e.snr_db = m.w.snr_db;
  double dphi_b = m.coh.dphi;
  e.coherence = m.coh.coherence;
  if (m.w.found) {
    e.phase_a = m.phase_a;
    e.phase_b = m.phase_b;
    e.tof_s = (m.w.k_peak_a + ab.first + 1) / fs_ - cfg_.echo_peak_delay_s;
    const double half = 0.5 * c_ * e.tof_s, a2 = 0.5 * cfg_.baseline_m;
    e.height_m = half > a2 ? std::sqrt(half * half - a2 * a2) : 0.0;
  }
  e.t_s = 0.5 * (ab.t + ba.t) + 0.5 * e.tof_s;
  const bool can_interleave = have_next && ab_next_ && m.w.found && ab_next_->z.size() == ba.z.size() &&
                              ab_next_->t - ab.t <= 2 * kMaxPairGapS && ab_next_->t > ab.t;
  if (can_interleave) {
    // Phase of A→B interpolated to the B→A instant: c1 + w·wrap(c2 − c1).
    const CoherentPhase c2 = coherent_phase(ab_next_->z, ba.z, m.w.k_lo, m.w.k_hi);
    const double wgt = (ba.t - ab.t) / (ab_next_->t - ab.t);
    dphi_b = m.coh.dphi + wgt * wrap_pi(c2.dphi - m.coh.dphi);
    e.coherence = 0.5 * (m.coh.coherence + c2.coherence);
    e.t_s = ba.t + 0.5 * e.tof_s;
    e.interleaved = true;
  }
  if (!m.w.found) {
    e.reject = Reject::kNoEcho;
    e.paper_reject = Reject::kNoEcho;
  } else if (m.w.saturated) {
    e.reject = Reject::kSaturated;
  } else if (m.w.snr_db < cfg_.echo.min_snr_db) {
    e.reject = Reject::kLowSnr;
  } else if (std::abs(m.w.centroid_offset) > cfg_.echo.max_index_mismatch) {
    e.reject = Reject::kIndexMismatch;
  } else if (e.coherence < cfg_.min_coherence) {
    e.reject = Reject::kLowCoherence;
  }
  ba_pending_.reset();
  emit(e, dphi_b, m.dphi_paper, out);
}

void VelocityEstimator::finalize(Estimate& e, double dphi_b, double dphi_p) const {
  const double a = cfg_.baseline_m;
  if (e.paper_reject == Reject::kNone) {
    const double dm = delta_m_from_phase(wrap_pi(dphi_p - *phi0_p_), c_, f_, cfg_.phase_sign);
    const auto v = velocity_paper(dm, e.tof_s, a, c_);
    if (!v) {
      e.paper_reject = Reject::kNoRoot;
    } else {
      e.v_paper = *v;
      if (std::abs(*v) > cfg_.max_speed_mps) e.paper_reject = Reject::kOverSpeed;
    }
  }
  if (e.reject == Reject::kNoEcho) return;
  const double dm = delta_m_from_phase(wrap_pi(dphi_b - *phi0_b_), c_, f_, cfg_.phase_sign);
  double v = cfg_.exact_inversion ? velocity_exact(dm, a, c_) : velocity_linear(dm, a, c_);
  if (cfg_.gyro_compensation && gyro_) {
    if (auto w = gyro_(e.t_s)) v += *w * (e.height_m + cfg_.com_above_sensors_m);
  }
  e.v_raw = v;
  e.v = v;
  if (e.reject == Reject::kNone && std::abs(v) > cfg_.max_speed_mps) e.reject = Reject::kOverSpeed;
}

void VelocityEstimator::emit(Estimate e, double dphi_b, double dphi_p, std::vector<Estimate>& out) {
  ++stats_.estimates;
  if (phi0_b_ && phi0_p_ && calib_.empty()) {
    finalize(e, dphi_b, dphi_p);
    out.push_back(e);
    return;
  }
  calib_.push_back({e, dphi_b, dphi_p});
  if (e.t_s - t_first_ >= cfg_.calib_static_s) calibrate_and_flush(out);
}

void VelocityEstimator::calibrate_and_flush(std::vector<Estimate>& out) {
  // Circular means of e^{jΔφ} over the static segment (good echoes only).
  std::complex<double> sb = 0, sp = 0;
  for (const auto& p : calib_) {
    if (p.e.t_s - t_first_ >= cfg_.calib_static_s || p.e.reject != Reject::kNone) continue;
    sb += std::polar(1.0, p.dphi_b);
    sp += std::polar(1.0, p.dphi_p);
  }
  if (!phi0_b_) phi0_b_ = std::abs(sb) > 0 ? std::arg(sb) : 0.0;
  if (!phi0_p_) phi0_p_ = std::abs(sp) > 0 ? std::arg(sp) : 0.0;
  for (auto& p : calib_) {
    const bool in_segment = p.e.t_s - t_first_ < cfg_.calib_static_s;
    finalize(p.e, p.dphi_b, p.dphi_p);
    if (in_segment) {
      p.e.reject = Reject::kCalibrating;
      p.e.paper_reject = Reject::kCalibrating;
    }
    out.push_back(p.e);
  }
  calib_.clear();
}

}  // namespace rig::analysis
