#include "sim/acoustics/air.hpp"

#include <cmath>

namespace rig::sim {
namespace {
constexpr double kT0 = 293.15;     // ISO 9613-1 reference temperature [K]
constexpr double kT01 = 273.16;    // triple point of water [K]
constexpr double kPref = 101.325;  // reference pressure [kPa]
}  // namespace

double water_vapour_fraction(const AirState& air) {
  const double t = air.temperature_c + 273.15;
  const double c = -6.8346 * std::pow(kT01 / t, 1.261) + 4.6151;
  const double psat_rel = std::pow(10.0, c);  // p_sat / p_ref
  return air.humidity_pct / 100.0 * psat_rel / (air.pressure_kpa / kPref);
}

double speed_of_sound(const AirState& air) {
  // Dry air: 331.3·sqrt(T/273.15). Vapour changes both molar mass and heat capacity ratio.
  const double x = water_vapour_fraction(air);
  const double t = air.temperature_c + 273.15;
  const double dry = 331.3 * std::sqrt(t / 273.15);
  const double cv = 2.5 * (1.0 - x) + (1.0 / 0.33) * x;  // in units of R: air γ=1.4, vapour γ≈1.33
  const double gamma = (cv + 1.0) / cv;
  const double molar = 28.9647 * (1.0 - x) + 18.015 * x;
  return dry * std::sqrt((gamma / 1.4) * (28.9647 / molar));
}

double absorption_db_per_m(double f, const AirState& air) {
  const double t = air.temperature_c + 273.15;
  const double pa = air.pressure_kpa / kPref;
  const double h = 100.0 * water_vapour_fraction(air);  // molar concentration in %
  const double fr_o = pa * (24.0 + 4.04e4 * h * (0.02 + h) / (0.391 + h));
  const double fr_n =
      pa * std::pow(t / kT0, -0.5) * (9.0 + 280.0 * h * std::exp(-4.170 * (std::pow(t / kT0, -1.0 / 3.0) - 1.0)));
  const double f2 = f * f;
  const double term = 1.84e-11 / pa * std::sqrt(t / kT0) +
                      std::pow(t / kT0, -2.5) * (0.01275 * std::exp(-2239.1 / t) / (fr_o + f2 / fr_o) +
                                                 0.1068 * std::exp(-3352.0 / t) / (fr_n + f2 / fr_n));
  return 8.686 * f2 * term;
}

}  // namespace rig::sim
