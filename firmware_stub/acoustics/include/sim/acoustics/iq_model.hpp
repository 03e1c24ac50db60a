#pragma once
// Generative IQ model of one ICU-10201 record (docs/physics.md §2): what receiver `rx` samples after
// transmitter `tx` fires at t_trig, for a drone moving along any Motion over a Surface.
//
//   z[k] = e^{j(φ_dev + 2πΔf·t_k)}·(z_spec + z_diff)[k] + x_air + x_pcb + ringdown + noise,
//   saturated to 25 000 LSB keeping the phase, rounded to int16, Q first.
//
// Specular paths come from exact event solving (kinematics.hpp); diffuse scatterers are culled to
// the beam footprint and to the record window, binned by delay (exact phase per scatterer,
// envelope position to 1/4 of the SMCLK period) and convolved with the envelope once per sample.
// Deterministic: same seed, same sequence of calls → same records.
// Threading: an IqModel is not thread-safe (RNG, caches); give each worker its own.
// Units: SI (m, s, Hz), amplitudes in LSB.

#include <complex>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "protocols/redswallow.hpp"
#include "sim/acoustics/air.hpp"
#include "sim/acoustics/envelope.hpp"
#include "sim/acoustics/kinematics.hpp"
#include "sim/acoustics/medium.hpp"
#include "sim/acoustics/rng.hpp"
#include "sim/acoustics/scatter_field.hpp"
#include "sim/acoustics/surface.hpp"

namespace rig::sim {

using protocols::IqSample;

/// Kit and transducer parameters. Values marked "assumption, to calibrate" in docs/physics.md §2.5 are
/// the defaults; scenario files override them (and record why).
struct AcousticParams {
  double fop_hz = 175000;      ///< nominal operating frequency of the group
  double fn_spread_hz = 1000;  ///< PMUT resonance spread, f_n = f_op + N(0, spread)
  double q_m = 15;
  int tx_cycles = 40;          ///< 640 SMCLK
  double beam_exponent = 1.0;  ///< D(θ) = cos^n θ for the specular path
  double a_ref_lsb = 3000;     ///< table echo peak at path length l_ref
  double l_ref_m = 1.12;
  double thermal_noise_lsb = 8;
  double ringdown_lsb = 20000, ringdown_tau_s = 130e-6, ringdown_freq_hz = 800;
  double direct_path_db = -15;      ///< X_air
  double structure_lsb = 300;       ///< A_pcb
  double drone_reflectivity = 0.5;  ///< second bounce (floor → drone → floor), below 0.3 m
  bool shared_clock = true;         ///< MUTCLK shared: no trigger skew, no frequency mismatch
  double delta_f_hz = 10;           ///< independent clocks: f_op mismatch between neighbours
  double saturation_lsb = 25000;
};

/// Per-pulse conditions the world supplies (resolved from thrust by AirflowModel).
struct PulseConditions {
  AirState air;
  double motor_noise_lsb = 0;  ///< per component, added in quadrature to thermal noise
  TurbulenceParams turbulence;
};

struct SensorSpec {
  int id = 0;
  Vec3 offset;  ///< body frame, from the centre of mass [m]
};

/// One device as drawn at start-up.
struct SensorDevice {
  SensorSpec spec;
  double fop_hz = 0;  ///< what the kit measures and reports ("Sensors FOP")
  double fn_hz = 0;   ///< PMUT resonance
  double phi_tx = 0, phi_lo = 0, phi_ring = 0;
};

struct SynthRecord {
  std::vector<IqSample> iq;
  float peak_lsb = 0;  ///< magnitude of the strongest sample after the ringdown
  double range_m = 0;  ///< one-way range the kit reports (SonicLib's 343 m/s), 0 if none
  bool detected = false;
};

class IqModel {
 public:
  IqModel(const AcousticParams& params, std::vector<SensorSpec> sensors, const Surface& surface, uint64_t seed);
  ~IqModel();
  IqModel(IqModel&&) noexcept;

  /// Switches the floor under the sensors. Each surface keeps its own scatterer field, so
  /// coming back to a surface finds the same scatterers where they were.
  void set_surface(const Surface& surface);
  const Surface& surface() const { return surface_; }
  const AcousticParams& params() const { return p_; }
  const SensorDevice& device(int id) const;
  const std::vector<SensorDevice>& devices() const { return devices_; }

  /// Synthesises one record. odr_div ∈ {2, 4, 8}; 1 ≤ n_samples ≤ 340. Throws
  /// std::invalid_argument for unknown sensor ids or out-of-range settings.
  void synthesize(const Motion& motion, const PulseConditions& cond, int tx, int rx, double t_trig, int odr_div,
                  int n_samples, SynthRecord& out);

  /// Number of scatterers evaluated by the last diffuse record (for benchmarks and tests).
  std::size_t last_scatterers() const { return last_scatterers_; }

 private:
  struct Impl;
  const Envelope& envelope(int tx, int rx, int odr_div);
  double diffuse_gain(double h, double c, double alpha, double f, const Envelope& env);
  int index_of(int id) const;

  AcousticParams p_;
  Surface surface_;
  std::vector<SensorDevice> devices_;
  uint64_t seed_;
  Rng rng_;
  Medium medium_;
  std::map<std::string, std::unique_ptr<ScatterField>> fields_;
  ScatterField* field_ = nullptr;
  std::unique_ptr<Impl> impl_;
  std::size_t last_scatterers_ = 0;
};

}  // namespace rig::sim
