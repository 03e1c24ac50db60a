#pragma once
// Air as the simulator's world sees it: speed of sound and absorption at the carrier.
// Units: °C, % relative humidity, kPa, Hz, m/s, dB/m. Pure functions, any thread.

namespace rig::sim {

struct AirState {
  double temperature_c = 20.0;
  double humidity_pct = 50.0;
  double pressure_kpa = 101.325;
};

/// Molar fraction of water vapour (0..1), saturation pressure per ISO 9613-1 Annex B.
double water_vapour_fraction(const AirState& air);

/// Ideal-gas mixture of dry air and water vapour: 343.2 m/s at 20 °C dry, +0.63 m/s at 50 % RH.
double speed_of_sound(const AirState& air);

/// ISO 9613-1 pure-tone atmospheric absorption coefficient (≈ 6.7 dB/m at 175 kHz, 20 °C, 50 %).
double absorption_db_per_m(double f_hz, const AirState& air);

}  // namespace rig::sim
