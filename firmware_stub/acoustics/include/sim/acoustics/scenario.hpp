#pragma once
// A recording scenario (fixtures/scenarios/*.json): surface, height, motion profile, motors,
// air, pulse schedule and every model parameter, and the generator that turns it into a Red
// Swallow log, a ground-truth CSV and an IMU CSV. The generator streams: memory stays bounded
// whatever the duration. Loading throws std::runtime_error naming the file and field.

#include <iosfwd>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "sim/acoustics/iq_model.hpp"
#include "sim/acoustics/motion_profiles.hpp"

namespace rig::protocols {
class JsonReader;
}

namespace rig::sim {
using protocols::JsonReader;

/// Thrust-dependent airflow and acoustic noise (docs/physics.md §1.6 "Airflow"). thrust is the motor
/// command as a fraction of full scale; everything scales from the values at hover thrust.
struct AirflowParams {
  double hover_thrust = 0.6;
  double motor_noise_lsb_at_hover = 130;  ///< σ_motor per IQ component
  double motor_noise_exponent = 1.5;      ///< σ_motor ∝ (thrust/hover)^n
  double sigma_u_at_hover_mps = 0.005;    ///< propwash turbulence along the ray, ∝ √thrust
  double sigma_t_at_hover_k = 0.01;
  double draft_mps = 0.0;
  double length_m = 0.03;
  double tau_c_s = 0.02;

  PulseConditions conditions(double thrust, const AirState& air) const;
};

struct PlatformParams {
  double baseline_m = 0.038;
  double sensor_below_com_m = 0.015;
  double lift_at_hover_m = 0.004;
  double pitch_rate_rms_at_hover = 0.1;  ///< rad/s, ∝ thrust/hover
  double pitch_f0_hz = 6.0;
  double vz_rms_at_hover_mps = 0.002;  ///< ∝ thrust/hover
  double vz_f0_hz = 4.0;
};

struct ImuParams {
  double rate_hz = 250;
  double gyro_noise_rps = 0.005, gyro_bias_rps = 0.002;
  double acc_noise_mps2 = 0.05, acc_bias_mps2 = 0.02;
  double range_noise_m = 0.002;
};

struct ProfileParams {
  std::string type = "back_and_forth";  ///< back_and_forth | constant | static
  double x_min_m = -0.25, x_max_m = 0.25;
  double speed_mps = 1.0, accel_mps2 = 2.0, dwell_s = 0.2;
};

struct PulseParams {
  std::string schedule = "alternating";  ///< alternating: A→B, B→A, A→B … at a fixed interval;
                                         ///< pairs: A→B, B→A, then idle to the pair period
  int odr_div = 2;
  int samples = 340;
  double interval_s = 0;  ///< between records; 0: record window + kit overhead
  double overhead_s = 1.0e-3;
  double pair_rate_hz = 50;  ///< pairs schedule only
};

struct Scenario {
  std::string name, description, origin;
  uint64_t seed = 1;
  double duration_s = 30;
  double static_lead_s = 2.0;  ///< stand still first, for the zero-velocity calibration
  double thrust = 0.6;
  AirState air;
  Surface surface;
  StandGeometry stand;
  ProfileParams profile;
  PulseParams pulses;
  AcousticParams acoustics;
  AirflowParams airflow;
  PlatformParams platform;
  ImuParams imu;

  double record_interval_s() const;
};

/// Readers for the parameter blocks (shared by scenario files and the simulator's config).
void read_acoustics(const JsonReader& r, AcousticParams& a);
void read_airflow(const JsonReader& r, AirflowParams& a);
void read_platform(const JsonReader& r, PlatformParams& p);
void read_imu(const JsonReader& r, ImuParams& m);

/// Parses a scenario; `origin` names it in errors. "surface": "<name>" resolves to
/// <surfaces_dir>/<name>.json (default <base_dir>/../surfaces); a value containing '/' or ending
/// in .json is a path relative to base_dir.
Scenario scenario_from_json(const nlohmann::json& j, const std::string& origin, const std::string& base_dir,
                            const std::string& surfaces_dir = "");
Scenario load_scenario(const std::string& path);

/// Writes the recording. Returns the number of records written.
struct RecordingSinks {
  std::ostream* log = nullptr;    ///< Red Swallow log
  std::ostream* truth = nullptr;  ///< CSV: t_s,x_m,vx_mps,z_m,vz_mps,pitch_rad,pitch_rate_rps,v_baseline_mps
  std::ostream* imu = nullptr;    ///< CSV: t_s,gyro_y_rps,acc_x_mps2,range_z_m
};
std::size_t generate_recording(const Scenario& s, const RecordingSinks& sinks);

/// The Motion a scenario describes (exposed for tests and benchmarks).
std::unique_ptr<StandMotion> make_motion(const Scenario& s);
std::vector<SensorSpec> make_sensors(const Scenario& s);

}  // namespace rig::sim
