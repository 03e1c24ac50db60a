#include "sim/acoustics/medium.hpp"

#include <algorithm>
#include <cmath>

namespace rig::sim {

void Medium::draw(Field& f, double h, double ell) {
  const double dx = 2.0 * kHalfWidth / (kColumns - 1);
  const double dz = h / kLayers;
  const double rx = std::exp(-dx / ell), sx = std::sqrt(1.0 - rx * rx);
  const double rz = std::exp(-dz / ell), sz = std::sqrt(1.0 - rz * rz);
  std::array<double, kColumns> row{}, prev{};
  for (int j = 0; j < kLayers; ++j) {
    double v = rng_.normal();
    for (int i = 0; i < kColumns; ++i) {
      if (i > 0) v = rx * v + sx * rng_.normal();
      row[i] = (j == 0) ? v : rz * prev[i] + sz * v;
      f[j * kColumns + i] = static_cast<float>(row[i]);
    }
    prev = row;
  }
}

void Medium::advance(double t, const TurbulenceParams& p, double h) {
  if (p.sigma_u_mps <= 0 && p.sigma_t_k <= 0) {
    t_ = t;
    return;
  }
  if (!init_) {
    for (auto& f : f_) draw(f, h, p.length_m);
    init_ = true;
    t_ = t;
    return;
  }
  const double dt = std::max(0.0, t - t_);
  t_ = t;
  if (dt == 0) return;
  const double rho = std::exp(-dt / p.tau_c_s);
  const double s = std::sqrt(1.0 - rho * rho);
  Field fresh;
  for (auto& f : f_) {
    draw(fresh, h, p.length_m);
    for (std::size_t k = 0; k < f.size(); ++k) {
      f[k] = static_cast<float>(rho * f[k] + s * fresh[k]);
    }
  }
}

double Medium::delay(double x_tx, double x_rx, double h, double c, const TurbulenceParams& p) const {
  const bool fields = init_ && (p.sigma_u_mps > 0 || p.sigma_t_k > 0);
  if (!fields && p.draft_mps == 0) return 0.0;
  const double x_mid = 0.5 * (x_tx + x_rx);
  const double dz = h / kLayers;
  const double dcol = 2.0 * kHalfWidth / (kColumns - 1);
  double sum = 0;  // Σ (u_along + δc) · dl
  for (int leg = 0; leg < 2; ++leg) {
    // Down leg: tx → midpoint (t̂_z < 0); up leg: midpoint → rx (t̂_z > 0).
    const double x0 = leg == 0 ? x_tx : x_mid, x1 = leg == 0 ? x_mid : x_rx;
    const double z0 = leg == 0 ? h : 0.0, z1 = leg == 0 ? 0.0 : h;
    const double len = std::hypot(x1 - x0, z1 - z0);
    const double tx = (x1 - x0) / len, tz = (z1 - z0) / len;
    const double dl = dz / std::abs(tz);
    for (int j = 0; j < kLayers; ++j) {
      const double z = (j + 0.5) * dz;
      const double x = x0 + (x1 - x0) * (z - z0) / (z1 - z0);
      double u = p.draft_mps * tx;
      if (fields) {
        int col = static_cast<int>(std::lround((x + kHalfWidth) / dcol));
        col = std::clamp(col, 0, kColumns - 1);
        const int k = j * kColumns + col;
        u += p.sigma_u_mps * (f_[0][k] * tx + f_[1][k] * tz);
        u += c * p.sigma_t_k * f_[2][k] / (2.0 * 293.15);
      }
      sum += u * dl;
    }
  }
  return -sum / (c * c);
}

}  // namespace rig::sim
