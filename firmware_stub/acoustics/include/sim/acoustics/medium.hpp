#pragma once
// Propwash turbulence and temperature fluctuations under the drone (docs/physics.md §2.4 "Medium").
// Three unit Gaussian fields (u_x, u_z, δT) on 24 height layers × 17 columns over ±4 cm around
// the sensors, in the drone frame. Covariance exp(−(|dx|+|dz|)/ℓ): the separable (L1) form of the
// exponential model, exact for an AR(1) process along each axis and O(cells) to draw, where the
// isotropic exp(−d/ℓ) would need a 408×408 Cholesky factor per draw. Between records the fields
// evolve as F ← ρF + √(1−ρ²)F_new, ρ = exp(−Δt/τ_c). Not thread-safe; owned by one IqModel.

#include <array>

#include "sim/acoustics/rng.hpp"

namespace rig::sim {

struct TurbulenceParams {
  double sigma_u_mps = 0.0;  ///< RMS of the flow components along the ray
  double sigma_t_k = 0.0;    ///< RMS temperature fluctuation
  double draft_mps = 0.0;    ///< mean horizontal air velocity along +x (a pure bias of −w)
  double length_m = 0.03;    ///< ℓ
  double tau_c_s = 0.02;     ///< correlation time
};

class Medium {
 public:
  static constexpr int kLayers = 24;
  static constexpr int kColumns = 17;
  static constexpr double kHalfWidth = 0.04;

  explicit Medium(uint64_t seed) : rng_(seed) {}

  /// Advances the fields to time t (seconds; monotonic calls).
  void advance(double t, const TurbulenceParams& p, double height_m);

  /// Extra delay [s] along the specular ray from tx (x_tx, h) via the floor midpoint to rx
  /// (x_rx, h), x relative to the sensors' centre. Odd in the flow term, even in δT.
  double delay(double x_tx, double x_rx, double height_m, double c, const TurbulenceParams& p) const;

 private:
  using Field = std::array<float, kLayers * kColumns>;
  void draw(Field& f, double height_m, double length_m);

  Rng rng_;
  std::array<Field, 3> f_{};  // u_x, u_z, δT
  double t_ = 0;
  bool init_ = false;
};

}  // namespace rig::sim
