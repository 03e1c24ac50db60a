#include "sim/acoustics/scenario.hpp"

#include <cmath>
#include <filesystem>
#include <ostream>

#include "protocols/json_fields.hpp"

namespace rig::sim {
using protocols::JsonReader;
using protocols::read_json_file;

PulseConditions AirflowParams::conditions(double thrust, const AirState& air) const {
  PulseConditions c;
  c.air = air;
  const double r = hover_thrust > 0 ? std::max(0.0, thrust) / hover_thrust : 0.0;
  c.motor_noise_lsb = motor_noise_lsb_at_hover * std::pow(r, motor_noise_exponent);
  c.turbulence.sigma_u_mps = sigma_u_at_hover_mps * std::sqrt(r);
  c.turbulence.sigma_t_k = sigma_t_at_hover_k * std::sqrt(r);
  c.turbulence.draft_mps = draft_mps;
  c.turbulence.length_m = length_m;
  c.turbulence.tau_c_s = tau_c_s;
  return c;
}

double Scenario::record_interval_s() const {
  if (pulses.interval_s > 0) return pulses.interval_s;
  const double fs = acoustics.fop_hz / pulses.odr_div;
  return pulses.samples / fs + pulses.overhead_s;
}

void read_acoustics(const JsonReader& r, AcousticParams& a) {
  r.only({"fop_hz", "fn_spread_hz", "q_m", "tx_cycles", "beam_exponent", "a_ref_lsb", "l_ref_m", "thermal_noise_lsb",
          "ringdown_lsb", "ringdown_tau_us", "ringdown_freq_hz", "direct_path_db", "structure_lsb",
          "drone_reflectivity", "clock", "delta_f_hz"});
  a.fop_hz = r.number("fop_hz", a.fop_hz, 40e3, 200e3);
  a.fn_spread_hz = r.number("fn_spread_hz", a.fn_spread_hz, 0, 10e3);
  a.q_m = r.number("q_m", a.q_m, 2, 100);
  a.tx_cycles = static_cast<int>(r.number("tx_cycles", a.tx_cycles, 1, 200));
  a.beam_exponent = r.number("beam_exponent", a.beam_exponent, 0, 20);
  a.a_ref_lsb = r.number("a_ref_lsb", a.a_ref_lsb, 1, 25000);
  a.l_ref_m = r.number("l_ref_m", a.l_ref_m, 0.05, 10);
  a.thermal_noise_lsb = r.number("thermal_noise_lsb", a.thermal_noise_lsb, 0, 5000);
  a.ringdown_lsb = r.number("ringdown_lsb", a.ringdown_lsb, 0, 30000);
  a.ringdown_tau_s = r.number("ringdown_tau_us", a.ringdown_tau_s * 1e6, 1, 2000) * 1e-6;
  a.ringdown_freq_hz = r.number("ringdown_freq_hz", a.ringdown_freq_hz, -1e4, 1e4);
  a.direct_path_db = r.number("direct_path_db", a.direct_path_db, -100, 20);
  a.structure_lsb = r.number("structure_lsb", a.structure_lsb, 0, 25000);
  a.drone_reflectivity = r.number("drone_reflectivity", a.drone_reflectivity, 0, 1);
  const std::string clock = r.string("clock", a.shared_clock ? "shared" : "independent");
  if (clock != "shared" && clock != "independent") r.fail("clock", "must be 'shared' or 'independent'");
  a.shared_clock = clock == "shared";
  a.delta_f_hz = r.number("delta_f_hz", a.delta_f_hz, 0, 1000);
}

void read_airflow(const JsonReader& r, AirflowParams& a) {
  r.only({"hover_thrust", "motor_noise_lsb_at_hover", "motor_noise_exponent", "sigma_u_at_hover_mps",
          "sigma_t_at_hover_k", "draft_mps", "length_m", "tau_c_ms"});
  a.hover_thrust = r.number("hover_thrust", a.hover_thrust, 0.05, 1);
  a.motor_noise_lsb_at_hover = r.number("motor_noise_lsb_at_hover", a.motor_noise_lsb_at_hover, 0, 5000);
  a.motor_noise_exponent = r.number("motor_noise_exponent", a.motor_noise_exponent, 0, 4);
  a.sigma_u_at_hover_mps = r.number("sigma_u_at_hover_mps", a.sigma_u_at_hover_mps, 0, 2);
  a.sigma_t_at_hover_k = r.number("sigma_t_at_hover_k", a.sigma_t_at_hover_k, 0, 2);
  a.draft_mps = r.number("draft_mps", a.draft_mps, -5, 5);
  a.length_m = r.number("length_m", a.length_m, 0.001, 1);
  a.tau_c_s = r.number("tau_c_ms", a.tau_c_s * 1e3, 0.1, 10000) * 1e-3;
}

void read_platform(const JsonReader& r, PlatformParams& p) {
  r.only({"baseline_m", "sensor_below_com_m", "lift_at_hover_m", "pitch_rate_rms_at_hover", "pitch_f0_hz",
          "vz_rms_at_hover_mps", "vz_f0_hz"});
  p.baseline_m = r.number("baseline_m", p.baseline_m, 0.005, 0.5);
  p.sensor_below_com_m = r.number("sensor_below_com_m", p.sensor_below_com_m, 0, 0.2);
  p.lift_at_hover_m = r.number("lift_at_hover_m", p.lift_at_hover_m, 0, 0.1);
  p.pitch_rate_rms_at_hover = r.number("pitch_rate_rms_at_hover", p.pitch_rate_rms_at_hover, 0, 5);
  p.pitch_f0_hz = r.number("pitch_f0_hz", p.pitch_f0_hz, 0.1, 100);
  p.vz_rms_at_hover_mps = r.number("vz_rms_at_hover_mps", p.vz_rms_at_hover_mps, 0, 1);
  p.vz_f0_hz = r.number("vz_f0_hz", p.vz_f0_hz, 0.1, 100);
}

void read_imu(const JsonReader& r, ImuParams& m) {
  r.only({"rate_hz", "gyro_noise_rps", "gyro_bias_rps", "acc_noise_mps2", "acc_bias_mps2", "range_noise_m"});
  m.rate_hz = r.number("rate_hz", m.rate_hz, 1, 2000);
  m.gyro_noise_rps = r.number("gyro_noise_rps", m.gyro_noise_rps, 0, 1);
  m.gyro_bias_rps = r.number("gyro_bias_rps", m.gyro_bias_rps, -1, 1);
  m.acc_noise_mps2 = r.number("acc_noise_mps2", m.acc_noise_mps2, 0, 10);
  m.acc_bias_mps2 = r.number("acc_bias_mps2", m.acc_bias_mps2, -10, 10);
  m.range_noise_m = r.number("range_noise_m", m.range_noise_m, 0, 0.5);
}

Scenario scenario_from_json(const nlohmann::json& j, const std::string& origin, const std::string& base_dir,
                            const std::string& surfaces_dir) {
  JsonReader r(j, origin);
  r.only({"name", "description", "seed", "duration_s", "static_lead_s", "surface", "height_m", "motors", "air",
          "profile", "pulses", "acoustics", "airflow", "platform", "imu"});
  Scenario s;
  s.origin = origin;
  s.name = r.string("name", "unnamed");
  s.description = r.string("description", "");
  s.seed = static_cast<uint64_t>(r.number("seed", 1, 0, 9.0e15));
  s.duration_s = r.number("duration_s", s.duration_s, 0.01, 24 * 3600.0);
  s.static_lead_s = r.number("static_lead_s", s.static_lead_s, 0, 3600);
  s.stand.height_m = r.number("height_m", 0.02, 5.0);

  const std::string surf = r.string("surface");
  namespace fs = std::filesystem;
  fs::path sp =
      (surf.find('/') != std::string::npos || surf.ends_with(".json"))
          ? fs::path(base_dir) / surf
          : (surfaces_dir.empty() ? fs::path(base_dir) / ".." / "surfaces" : fs::path(surfaces_dir)) / (surf + ".json");
  std::error_code ec;  // not the throwing overload: its error would name neither file nor field
  if (!fs::exists(sp, ec)) r.fail("surface", "'" + surf + "': no surface file " + sp.lexically_normal().string());
  s.surface = load_surface(sp.lexically_normal().string());

  if (auto m = r.object("motors")) {
    m->only({"thrust"});
    s.thrust = m->number("thrust", s.thrust, 0, 1);
  }
  if (auto a = r.object("air")) {
    a->only({"temperature_c", "humidity_pct", "pressure_kpa"});
    s.air.temperature_c = a->number("temperature_c", s.air.temperature_c, -20, 50);
    s.air.humidity_pct = a->number("humidity_pct", s.air.humidity_pct, 0, 100);
    s.air.pressure_kpa = a->number("pressure_kpa", s.air.pressure_kpa, 50, 120);
  }
  if (auto p = r.object("profile")) {
    p->only({"type", "x_min_m", "x_max_m", "speed_mps", "accel_mps2", "dwell_s"});
    s.profile.type = p->string("type", s.profile.type);
    if (s.profile.type != "back_and_forth" && s.profile.type != "constant" && s.profile.type != "static")
      p->fail("type", "must be back_and_forth, constant or static");
    s.profile.x_min_m = p->number("x_min_m", s.profile.x_min_m, -10, 10);
    s.profile.x_max_m = p->number("x_max_m", s.profile.x_max_m, -10, 10);
    s.profile.speed_mps = p->number("speed_mps", s.profile.speed_mps, -5, 5);
    s.profile.accel_mps2 = p->number("accel_mps2", s.profile.accel_mps2, 0.01, 100);
    s.profile.dwell_s = p->number("dwell_s", s.profile.dwell_s, 0, 100);
    if (s.profile.type == "back_and_forth" && !(s.profile.x_max_m > s.profile.x_min_m))
      p->fail("x_max_m", "must be greater than x_min_m");
    if (s.profile.type == "back_and_forth" && !(s.profile.speed_mps > 0))
      p->fail("speed_mps", "must be > 0 for back_and_forth");
  }
  if (auto p = r.object("pulses")) {
    p->only({"schedule", "odr_div", "samples", "interval_ms", "overhead_ms", "pair_rate_hz"});
    s.pulses.schedule = p->string("schedule", s.pulses.schedule);
    if (s.pulses.schedule != "alternating" && s.pulses.schedule != "pairs")
      p->fail("schedule", "must be 'alternating' or 'pairs'");
    s.pulses.odr_div = static_cast<int>(p->number("odr_div", s.pulses.odr_div, 2, 8));
    if (s.pulses.odr_div != 2 && s.pulses.odr_div != 4 && s.pulses.odr_div != 8)
      p->fail("odr_div", "must be 2, 4 or 8 (ODR = f_op/2, /4, /8)");
    s.pulses.samples = static_cast<int>(p->number("samples", s.pulses.samples, 16, 340));
    s.pulses.interval_s = p->number("interval_ms", 0, 0, 10000) * 1e-3;
    s.pulses.overhead_s = p->number("overhead_ms", s.pulses.overhead_s * 1e3, 0, 1000) * 1e-3;
    s.pulses.pair_rate_hz = p->number("pair_rate_hz", s.pulses.pair_rate_hz, 0.1, 1000);
  }
  if (auto a = r.object("acoustics")) read_acoustics(*a, s.acoustics);
  if (auto a = r.object("airflow")) read_airflow(*a, s.airflow);
  if (auto p = r.object("platform")) read_platform(*p, s.platform);
  if (auto m = r.object("imu")) read_imu(*m, s.imu);
  s.stand.sensor_below_com_m = s.platform.sensor_below_com_m;
  const double window = s.pulses.samples / (s.acoustics.fop_hz / s.pulses.odr_div);
  if (s.pulses.interval_s > 0 && s.pulses.interval_s < window) {
    r.fail("pulses.interval_ms",
           "is shorter than the record window (" + std::to_string(window * 1e3) + " ms): the kit cannot do that");
  }
  return s;
}

Scenario load_scenario(const std::string& path) {
  const auto dir = std::filesystem::path(path).parent_path().string();
  return scenario_from_json(read_json_file(path), path, dir.empty() ? "." : dir);
}

std::unique_ptr<StandMotion> make_motion(const Scenario& s) {
  std::shared_ptr<const CarriageProfile> carriage;
  const auto& p = s.profile;
  if (p.type == "back_and_forth") {
    carriage =
        std::make_shared<BackAndForth>(p.x_min_m, p.x_max_m, p.speed_mps, p.accel_mps2, p.dwell_s, s.static_lead_s);
  } else {
    carriage = std::make_shared<ConstantVelocity>(p.x_min_m, p.type == "static" ? 0.0 : p.speed_mps);
  }
  const double r = s.airflow.hover_thrust > 0 ? s.thrust / s.airflow.hover_thrust : 0.0;
  StandGeometry g = s.stand;
  g.lift_m = s.platform.lift_at_hover_m * std::min(r, 1.5);
  const double span = s.duration_s + 1.0;
  JitterTrack pitch(s.platform.pitch_rate_rms_at_hover * r, s.platform.pitch_f0_hz, 0.3, span, hash_seed(s.seed, 21));
  JitterTrack vert(s.platform.vz_rms_at_hover_mps * r, s.platform.vz_f0_hz, 0.3, span, hash_seed(s.seed, 22));
  return std::make_unique<StandMotion>(carriage, g, std::move(pitch), std::move(vert));
}

std::vector<SensorSpec> make_sensors(const Scenario& s) {
  const double a = s.platform.baseline_m, d = -s.platform.sensor_below_com_m;
  return {SensorSpec{0, {-a / 2, 0, d}}, SensorSpec{1, {a / 2, 0, d}}};
}

std::size_t generate_recording(const Scenario& s, const RecordingSinks& out) {
  auto motion = make_motion(s);
  IqModel model(s.acoustics, make_sensors(s), s.surface, s.seed);
  const PulseConditions cond = s.airflow.conditions(s.thrust, s.air);
  const double interval = s.record_interval_s();

  protocols::RsHeader h;
  h.sample_rate_sps = 1.0 / interval;
  for (const auto& d : model.devices()) {
    protocols::RsSensorInfo si;
    si.id = d.spec.id;
    si.fop_hz = static_cast<uint32_t>(std::lround(d.fop_hz));
    si.nb_samples = s.pulses.samples;
    si.range_cm = protocols::rs_range_labels(
        protocols::rs_max_range_mm(s.pulses.samples, s.acoustics.fop_hz, s.pulses.odr_div), s.pulses.samples, 0, 1);
    h.sensors.push_back(std::move(si));
  }
  std::string buf;
  if (out.log) {
    protocols::rs_write_header(buf, h);
    *out.log << buf;
  }

  // Ground truth and IMU on their own grids, interleaved in time with the records.
  Rng imu_rng(hash_seed(s.seed, 31));
  const double truth_dt = 1e-3, imu_dt = 1.0 / s.imu.rate_hz;
  std::size_t n_truth = 0, n_imu = 0;
  if (out.truth) *out.truth << "t_s,x_m,vx_mps,z_m,vz_mps,pitch_rad,pitch_rate_rps,v_baseline_mps\n";
  if (out.imu) *out.imu << "t_s,gyro_y_rps,acc_x_mps2,range_z_m\n";
  auto emit_side = [&](double until) {
    char line[256];
    for (double t = n_truth * truth_dt; out.truth && t <= until && t <= s.duration_s; t = ++n_truth * truth_dt) {
      const BodyState b = motion->at(t);
      const double vb = b.vel.x * std::cos(b.pitch) - b.vel.z * std::sin(b.pitch);
      std::snprintf(line, sizeof line, "%.4f,%.6f,%.6f,%.6f,%.6f,%.7f,%.6f,%.6f\n", t, b.pos.x, b.vel.x, b.pos.z,
                    b.vel.z, b.pitch, b.pitch_rate, vb);
      *out.truth << line;
    }
    for (double t = n_imu * imu_dt; out.imu && t <= until && t <= s.duration_s; t = ++n_imu * imu_dt) {
      const BodyState b = motion->at(t);
      const double gyro = b.pitch_rate + s.imu.gyro_bias_rps + s.imu.gyro_noise_rps * imu_rng.normal();
      const double acc = b.acc.x + 9.81 * b.pitch + s.imu.acc_bias_mps2 + s.imu.acc_noise_mps2 * imu_rng.normal();
      const double rz = b.pos.z - s.platform.sensor_below_com_m + s.imu.range_noise_m * imu_rng.normal();
      std::snprintf(line, sizeof line, "%.4f,%.6f,%.5f,%.4f\n", t, gyro, acc, rz);
      *out.imu << line;
    }
  };

  SynthRecord rec;
  protocols::RsRecord rr;
  rr.log_id = 1;
  std::size_t count = 0;
  const bool pairs = s.pulses.schedule == "pairs";
  const double pair_period = std::max(2 * interval, 1.0 / s.pulses.pair_rate_hz);
  for (std::size_t slot = 0;; ++slot) {
    const double t = pairs ? static_cast<double>(slot / 2) * pair_period + static_cast<double>(slot % 2) * interval
                           : static_cast<double>(slot) * interval;
    if (t > s.duration_s) break;
    const int tx = slot % 2 == 0 ? 0 : 1, rx = 1 - tx;
    model.synthesize(*motion, cond, tx, rx, t, s.pulses.odr_div, s.pulses.samples, rec);
    emit_side(t);
    if (out.log) {
      rr.time_s = protocols::rs_kit_time_s(static_cast<uint64_t>(std::llround(t * 1e6)));
      rr.tx_id = tx;
      rr.rx_id = rx;
      rr.detected = rec.detected;
      rr.range_cm = rec.detected ? std::round(rec.range_m * 1000.0) / 10.0 : protocols::kRsNoTargetRangeCm;
      rr.amplitude = static_cast<uint32_t>(rec.peak_lsb);
      rr.annotation = static_cast<uint32_t>(slot % 2);
      rr.iq = rec.iq;
      buf.clear();
      protocols::rs_write_record(buf, rr);
      *out.log << buf;
    }
    ++count;
  }
  emit_side(s.duration_s);
  return count;
}

}  // namespace rig::sim
