#include "rig/analysis/velocity_formulas.hpp"

#include <cmath>
#include <numbers>

namespace rig::analysis {

double exact_delta_m(double a, double beta) {
  return 2 * a * beta / (1 - beta * beta);
}

double velocity_linear(double dm, double a, double c) {
  return c * dm / (2 * a);
}

double velocity_exact(double dm, double a, double c) {
  if (std::abs(dm) < 1e-15) return c * dm / (2 * a);
  return c * (std::sqrt(a * a + dm * dm) - a) / dm;
}

std::optional<double> velocity_paper(double dm, double t1, double a, double c0) {
  const double disc = 4 * a * a + 8 * t1 * c0 * dm;
  if (disc < 0 || t1 <= 0) return std::nullopt;
  return (-2 * a + std::sqrt(disc)) / (4 * t1);  // the '+' root is the one near 0
}

double delta_m_from_phase(double dphi, double c, double f, double sign) {
  return -sign * dphi * (c / f) / (2 * std::numbers::pi);
}

double wrap_velocity(double a, double c, double f) {
  return c * c / (4 * a * f);
}

double speed_of_sound_estimate(double t_c, double rh) {
  return 331.3 * std::sqrt(1 + t_c / 273.15) + 0.0124 * rh;
}

double wrap_pi(double x) {
  x = std::remainder(x, 2 * std::numbers::pi);
  return x <= -std::numbers::pi ? x + 2 * std::numbers::pi : x;
}

}  // namespace rig::analysis
