#pragma once
// Internal: the diffuse (scatterer) part of one record, and the carrier phasor helper.
// See iq_model.hpp for the model; this file holds the hot loop.

#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include "sim/acoustics/envelope.hpp"
#include "sim/acoustics/kinematics.hpp"
#include "sim/acoustics/scatter_field.hpp"

namespace rig::sim {

/// e^{−j2π·f·τ}, the argument reduced in double before a float sincos.
inline std::complex<float> carrier(double f, double tau) {
  const double cycles = f * tau;
  const double frac = cycles - std::floor(cycles);
  float sn, cs;
  ::sincosf(static_cast<float>(-2.0 * std::numbers::pi * frac), &sn, &cs);
  return {cs, sn};
}

struct DiffuseSpec {
  SensorTrack ttx, trx;  ///< sensor paths around the echo
  double t_trig = 0;
  double t_first = 0;  ///< time (after the trigger) of the first output sample
  int n_out = 0;       ///< output samples from t_first on
  double shift = 0;    ///< medium delay + trigger skew
  double c = 343, f_tx = 175e3, alpha = 0, gain = 0, l_nom = 1;
  double obliquity_exponent = 1, radius = 0.3;
};

/// Adds the diffuse echo to out[0 .. n_out). Returns the number of scatterers used.
std::size_t add_diffuse(ScatterField& field, const Envelope& env, const DiffuseSpec& d,
                        std::vector<std::complex<float>>& bins, std::complex<float>* out);

}  // namespace rig::sim
