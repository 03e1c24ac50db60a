#pragma once
// Closed forms of the two-way method (docs/physics.md §1.2–1.4). Units: m, s, m/s, rad, Hz.
// Δm = L_AB − L_BA (path A→B minus path B→A); v > 0 means moving from A toward B.
// Pure functions, any thread, no errors beyond NaN/nullopt as documented.

#include <optional>

namespace rig::analysis {

/// Exact path difference for a rigid translation at β = v/c: 2aβ/(1 − β²), independent of h.
double exact_delta_m(double a, double beta);

/// Linear inversion v = c·Δm/(2a) (relative error β²).
double velocity_linear(double delta_m, double a, double c);

/// Exact inversion β = (√(a² + Δm²) − a)/Δm.
double velocity_exact(double delta_m, double a, double c);

/// The BatDeck paper's quadratic formula v = (−2a + √(4a² + 8·t1·c0·Δm))/(4·t1), the root closest
/// to zero, t1 the A→B time of flight. Biased and not odd in v (docs/physics.md §1.3); nullopt when
/// it has no real root (v < −a/(4·t1)). Kept as a labelled comparison mode.
std::optional<double> velocity_paper(double delta_m, double t1, double a, double c0);

/// Path difference from a phase difference Δφ = φ_AB − φ_BA: Δm = −s·Δφ·λ/(2π), λ = c/f.
/// s = ±1 is the demodulator's sign convention (calibrated once by moving the stand in +x).
double delta_m_from_phase(double dphi, double c, double f, double sign);

/// Velocity at which the phase difference wraps (|Δφ| = π): c²/(4·a·f).
double wrap_velocity(double a, double c, double f);

/// Speed of sound the estimator assumes: 331.3·√(1 + T/273.15) plus a humidity term
/// (0.0124 m/s per % RH near room temperature). Deliberately simpler than the simulator's model.
double speed_of_sound_estimate(double temperature_c, double humidity_pct);

/// Wraps an angle to (−π, π].
double wrap_pi(double x);

}  // namespace rig::analysis
