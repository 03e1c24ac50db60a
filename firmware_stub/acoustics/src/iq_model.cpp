#include "sim/acoustics/iq_model.hpp"

#include "diffuse.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string>
#include <tuple>

namespace rig::sim {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kKitSoundSpeed = protocols::kRsSoundSpeedMps;  // what SonicLib assumes when it converts to range
using cf = std::complex<float>;

// e^{-j2π·f·τ} with the argument reduced in double before the float sincos.

}  // namespace

struct IqModel::Impl {
  std::map<std::tuple<int, int, int>, Envelope> envelopes;
  // Diffuse gain cache, keyed by height in mm and rounded c, α.
  std::map<std::tuple<std::string, long, long, long, int>, double> gains;
  std::vector<cf> z, bins;  // bins: delay bins of the diffuse convolution
};

IqModel::IqModel(const AcousticParams& params, std::vector<SensorSpec> sensors, const Surface& surface, uint64_t seed)
    : p_(params),
      surface_(surface),
      seed_(seed),
      rng_(seed),
      medium_(hash_seed(seed, 7)),
      impl_(std::make_unique<Impl>()) {
  Rng dev_rng(hash_seed(seed, 3));
  for (std::size_t i = 0; i < sensors.size(); ++i) {
    SensorDevice d;
    d.spec = sensors[i];
    d.fop_hz = p_.shared_clock ? p_.fop_hz : p_.fop_hz + p_.delta_f_hz * (0.5 - static_cast<double>(i));
    d.fn_hz = p_.fop_hz + p_.fn_spread_hz * dev_rng.normal();
    d.phi_tx = dev_rng.uniform(0, kTwoPi);
    d.phi_lo = dev_rng.uniform(0, kTwoPi);
    d.phi_ring = dev_rng.uniform(0, kTwoPi);
    devices_.push_back(d);
  }
  set_surface(surface);
}

IqModel::~IqModel() = default;
IqModel::IqModel(IqModel&&) noexcept = default;

void IqModel::set_surface(const Surface& s) {
  surface_ = s;
  // The salt keeps each surface's scatterers independent of the others'.
  uint64_t salt = 0;
  for (char ch : s.name) salt = salt * 131 + static_cast<unsigned char>(ch);
  field_ = nullptr;
  if (s.has_diffuse()) {
    auto& f = fields_[s.name];
    if (!f) f = std::make_unique<ScatterField>(hash_seed(seed_, 11, salt), s.scatterer_density_per_m2);
    field_ = f.get();
  }
}

int IqModel::index_of(int id) const {
  for (std::size_t i = 0; i < devices_.size(); ++i)
    if (devices_[i].spec.id == id) return static_cast<int>(i);
  throw std::invalid_argument("unknown sensor id " + std::to_string(id));
}

const SensorDevice& IqModel::device(int id) const {
  return devices_[static_cast<std::size_t>(index_of(id))];
}

const Envelope& IqModel::envelope(int tx, int rx, int odr) {
  // The cascade commutes: key on the unordered pair so AB and BA share one envelope.
  const auto key = std::make_tuple(std::min(tx, rx), std::max(tx, rx), odr);
  auto it = impl_->envelopes.find(key);
  if (it == impl_->envelopes.end()) {
    EnvelopeSpec s;
    s.f_op_hz = device(rx).fop_hz;
    s.f_tx_hz = device(tx).fn_hz;
    s.f_rx_hz = device(rx).fn_hz;
    s.q_m = p_.q_m;
    s.tx_cycles = p_.tx_cycles;
    s.odr_div = odr;
    it = impl_->envelopes.emplace(key, Envelope(s)).first;
  }
  return it->second;
}

// Gain G_d that puts the mean diffuse peak power diffuse_level_db below a table (R = 1) echo at
// this height: E|z_diff(t)|² = G_d²·density·∫ w(ρ)²|E(t − τ(ρ))|² dA, maximised over t.
double IqModel::diffuse_gain(double h, double c, double alpha, double f, const Envelope& env) {
  const auto key = std::make_tuple(surface_.name, std::lround(h * 1000), std::lround(c * 10), std::lround(alpha * 100),
                                   static_cast<int>(env.samples().size()));
  auto it = impl_->gains.find(key);
  if (it != impl_->gains.end()) return it->second;
  (void)f;
  const double n = surface_.obliquity_exponent;
  const int kRad = 600;
  const double rmax = surface_.footprint_radius_m;
  std::vector<double> tau(kRad), wa(kRad);
  for (int i = 0; i < kRad; ++i) {
    const double rho = (i + 0.5) * rmax / kRad;
    const double r = std::hypot(h, rho);
    const double w = std::pow(h / r, 2 * n) / (r * r) * std::pow(10.0, -alpha * 2 * r / 20);
    tau[static_cast<std::size_t>(i)] = 2 * r / c;
    wa[static_cast<std::size_t>(i)] = w * w * surface_.scatterer_density_per_m2 * kTwoPi * rho * rmax / kRad;
  }
  double pmax = 0;
  const double t0 = 2 * h / c;
  for (double t = t0; t < t0 + env.duration_s(); t += 2e-6) {
    double pw = 0;
    for (int i = 0; i < kRad; ++i)
      pw += wa[static_cast<std::size_t>(i)] * std::norm(env.at(t - tau[static_cast<std::size_t>(i)]));
    pmax = std::max(pmax, pw);
  }
  const double a0 = p_.a_ref_lsb * p_.l_ref_m * std::pow(10.0, alpha * p_.l_ref_m / 20);
  const double spec = a0 * std::pow(10.0, -alpha * 2 * h / 20) / (2 * h) * env.peak_magnitude();
  const double target = spec * spec * std::pow(10.0, surface_.diffuse_level_db / 10);
  const double g = pmax > 0 ? std::sqrt(target / pmax) : 0.0;
  impl_->gains.emplace(key, g);
  return g;
}

void IqModel::synthesize(const Motion& motion, const PulseConditions& cond, int tx, int rx, double t_trig, int odr,
                         int n, SynthRecord& out) {
  if (odr != 2 && odr != 4 && odr != 8) throw std::invalid_argument("ODR divider must be 2, 4 or 8");
  if (n < 1 || n > protocols::kRsMaxSamples) throw std::invalid_argument("record length must be 1..340 samples");
  const SensorDevice& dt = device(tx);
  const SensorDevice& dr = device(rx);
  const Envelope& env = envelope(tx, rx, odr);
  const double f_tx = dt.fop_hz, f_rx = dr.fop_hz;
  const double fs = f_rx / odr;
  const double c = speed_of_sound(cond.air);
  const double alpha = absorption_db_per_m(f_tx, cond.air);
  const double a0 = p_.a_ref_lsb * p_.l_ref_m * std::pow(10.0, alpha * p_.l_ref_m / 20);
  const bool pitch_catch = tx != rx;
  const double df = f_tx - f_rx;
  const double smclk = 1.0 / (16.0 * p_.fop_hz);
  const double skew =
      (p_.shared_clock || !pitch_catch) ? 0.0 : rng_.uniform(-0.5, 0.5) * smclk - rng_.uniform(-0.5, 0.5) * smclk;

  auto& z = impl_->z;
  z.assign(static_cast<std::size_t>(n), cf{});
  auto t_of = [&](int k) { return (k + 1) / fs; };

  const BodyState b0 = motion.at(t_trig);
  const Vec3 ptx = body_point(b0, dt.spec.offset), prx = body_point(b0, dr.spec.offset);
  const double h = 0.5 * (ptx.z + prx.z);
  medium_.advance(t_trig, cond.turbulence, h);
  const double dtau_med = medium_.delay(dt.spec.offset.x, dr.spec.offset.x, h, c, cond.turbulence);

  // --- specular echo -----------------------------------------------------------------------
  const double tau_nom = std::hypot(ptx.z + prx.z, prx.x - ptx.x) / c;
  const double coherent = std::exp(-2.0 * std::pow(kTwoPi * f_tx / c * surface_.roughness_rms_m, 2));
  const double r_eff = surface_.reflection * coherent;
  const int k_first = std::max(0, static_cast<int>(std::floor(tau_nom * fs)) - 2);
  const int k_last = std::min(n - 1, static_cast<int>(std::ceil((tau_nom + env.duration_s()) * fs)));
  if (r_eff > 1e-6 && k_first <= k_last) {
    // Incidence angles on each sensor's axis (the axis tilts with pitch).
    const double ray = std::atan2(prx.x - ptx.x, ptx.z + prx.z);
    const double d =
        std::pow(std::cos(ray - b0.pitch), p_.beam_exponent) * std::pow(std::cos(ray + b0.pitch), p_.beam_exponent);
    // Exact solves every 8 samples; τ is smooth within a record, so interpolate between them.
    constexpr int kStep = 8;
    double tau_prev = specular_path(motion, dt.spec.offset, dr.spec.offset, t_trig + t_of(k_first), c) / c;
    for (int k0 = k_first; k0 <= k_last; k0 += kStep) {
      const int k1 = std::min(k0 + kStep, k_last);
      const double tau_next =
          k1 == k0 ? tau_prev : specular_path(motion, dt.spec.offset, dr.spec.offset, t_trig + t_of(k1), c) / c;
      for (int k = k0; k < (k1 == k_last ? k1 + 1 : k1); ++k) {
        const double u = k1 == k0 ? 0.0 : static_cast<double>(k - k0) / (k1 - k0);
        const double tau = tau_prev + u * (tau_next - tau_prev);
        const double te = tau + dtau_med + skew;
        const cf e = env.at(t_of(k) - te);
        if (e == cf{}) continue;
        const double len = tau * c;
        const double amp = r_eff * d * a0 * std::pow(10.0, -alpha * len / 20) / len;
        z[static_cast<std::size_t>(k)] += static_cast<float>(amp) * e * carrier(f_tx, te);
      }
      tau_prev = tau_next;
    }
    // Second bounce (floor → drone → floor) at about twice the delay, at low height.
    if (h < 0.3) {
      const double tau2 = 2 * tau_nom + dtau_med + skew;
      const double len2 = 2 * tau_nom * c;
      const double amp2 = r_eff * r_eff * p_.drone_reflectivity * a0 * std::pow(10.0, -alpha * len2 / 20) / len2;
      for (int k = 0; k < n; ++k) {
        const cf e = env.at(t_of(k) - tau2);
        if (e != cf{}) z[static_cast<std::size_t>(k)] += static_cast<float>(amp2) * e * carrier(f_tx, tau2);
      }
    }
  }

  // --- diffuse echo (scatterers fixed in the floor frame) --------------------------------------
  last_scatterers_ = 0;
  if (field_ && pitch_catch) {
    const double gd = diffuse_gain(h, c, alpha, f_tx, env);
    const int k_exp = static_cast<int>(tau_nom * fs) - 1;
    const int k_lo = std::clamp(k_exp - 5, 0, n - 1);
    const int k_hi = std::clamp(k_exp + static_cast<int>(1e-3 * fs), 0, n - 1);
    const double t_mid = t_trig + tau_nom + env.peak_time_s();
    const BodyState bm = motion.at(t_mid);
    DiffuseSpec d;
    d.trx = sensor_track(bm, dr.spec.offset, t_mid);
    d.ttx = sensor_track(bm, dt.spec.offset, t_mid);
    d.t_trig = t_trig;
    d.t_first = t_of(k_lo);
    d.n_out = k_hi - k_lo + 1;
    d.shift = dtau_med + skew;
    d.c = c;
    d.f_tx = f_tx;
    d.alpha = alpha;
    d.gain = gd;
    d.l_nom = tau_nom * c;
    d.obliquity_exponent = surface_.obliquity_exponent;
    d.radius = surface_.footprint_radius_m;
    last_scatterers_ = add_diffuse(*field_, env, d, impl_->bins, &z[static_cast<std::size_t>(k_lo)]);
  }

  // Device phases and frequency mismatch multiply the acoustic paths.
  const double phi_dev = dt.phi_tx - dr.phi_lo;
  for (int k = 0; k < n; ++k) {
    if (z[static_cast<std::size_t>(k)] == cf{}) continue;
    const float ph = static_cast<float>(std::fmod(phi_dev + kTwoPi * df * t_of(k), kTwoPi));
    z[static_cast<std::size_t>(k)] *= cf(std::cos(ph), std::sin(ph));
  }

  // --- early-record artefacts ------------------------------------------------------------------
  if (pitch_catch) {
    const double a = (dr.spec.offset - dt.spec.offset).norm();
    const double t_air = a / c;
    const float amp_air = static_cast<float>(a0 / a * std::pow(10.0, p_.direct_path_db / 20));
    const cf rot_air =
        carrier(f_tx, t_air) * cf(std::cos(static_cast<float>(phi_dev)), std::sin(static_cast<float>(phi_dev)));
    const cf rot_pcb(std::cos(static_cast<float>(dt.phi_tx + dr.phi_ring)),
                     std::sin(static_cast<float>(dt.phi_tx + dr.phi_ring)));
    const auto k_end = std::min(n, static_cast<int>((t_air + env.duration_s()) * fs) + 1);
    for (int k = 0; k < k_end; ++k) {
      const double tk = t_of(k);
      z[static_cast<std::size_t>(k)] +=
          amp_air * env.at(tk - t_air) * rot_air + static_cast<float>(p_.structure_lsb) * env.at(tk - 2e-6) * rot_pcb;
    }
    const auto k_ring = std::min(n, static_cast<int>(8 * p_.ringdown_tau_s * fs) + 1);
    for (int k = 0; k < k_ring; ++k) {
      const double tk = t_of(k);
      const float ph = static_cast<float>(dr.phi_ring + kTwoPi * p_.ringdown_freq_hz * tk);
      z[static_cast<std::size_t>(k)] +=
          static_cast<float>(p_.ringdown_lsb * std::exp(-tk / p_.ringdown_tau_s)) * cf(std::cos(ph), std::sin(ph));
    }
  } else {
    // Pulse-echo: the transmitter saturates its own receiver, then rings down with τ_p = Q/(πf).
    const double burst = p_.tx_cycles / f_tx;
    const double tau_p = p_.q_m / (std::numbers::pi * f_tx);
    const cf rot(std::cos(static_cast<float>(dr.phi_ring)), std::sin(static_cast<float>(dr.phi_ring)));
    for (int k = 0; k < n; ++k) {
      const double tk = t_of(k);
      const double lvl = tk < burst ? 25000.0 : 25000.0 * std::exp(-(tk - burst) / (4 * tau_p));
      if (lvl < 1e-3) break;
      z[static_cast<std::size_t>(k)] += static_cast<float>(lvl) * rot;
    }
  }

  // --- noise, saturation, quantisation ---------------------------------------------------------
  const double sigma = std::hypot(p_.thermal_noise_lsb, cond.motor_noise_lsb);
  out.iq.resize(static_cast<std::size_t>(n));
  const float sat = static_cast<float>(p_.saturation_lsb);
  out.peak_lsb = 0;
  int k_peak = -1;
  const int k_search = std::min(n, static_cast<int>(1e-3 * fs));
  for (int k = 0; k < n; ++k) {
    cf v = z[static_cast<std::size_t>(k)] +
           cf(static_cast<float>(sigma * rng_.normal()), static_cast<float>(sigma * rng_.normal()));
    const float m = std::abs(v);
    if (m > sat) v *= sat / m;
    auto q16 = [](float x) { return static_cast<int16_t>(std::clamp(std::lround(x), -32768L, 32767L)); };
    out.iq[static_cast<std::size_t>(k)] = IqSample{q16(v.imag()), q16(v.real())};
    if (k >= k_search && std::min(m, sat) > out.peak_lsb) {
      out.peak_lsb = std::min(m, sat);
      k_peak = k;
    }
  }
  out.detected = k_peak >= 0 && out.peak_lsb > 8.0 * sigma;
  out.range_m = out.detected ? 0.5 * kKitSoundSpeed * (t_of(k_peak) - env.peak_time_s()) : 0.0;
}

}  // namespace rig::sim
