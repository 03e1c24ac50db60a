#include "sim/world/world.hpp"

#include <cmath>
#include <filesystem>
#include <numbers>
#include <stdexcept>

#include "protocols/json_fields.hpp"

namespace rig::sim {
using protocols::JsonReader;
using protocols::read_json_file;
namespace {

constexpr double kJitterDt = 1e-3;
constexpr double kZeta = 0.3;
constexpr double kHistoryS = 10.0;

struct JitterWindow {
  double t_first = 0;
  std::vector<std::pair<double, double>> s;  // (value, rate)
  double value(double t) const {
    if (s.size() < 2) return s.empty() ? 0.0 : s[0].first;
    const double u = std::clamp((t - t_first) / kJitterDt, 0.0, static_cast<double>(s.size() - 2));
    const auto k = static_cast<std::size_t>(u);
    const double a = u - static_cast<double>(k);
    const double h00 = 2 * a * a * a - 3 * a * a + 1, h10 = a * a * a - 2 * a * a + a;
    const double h01 = -2 * a * a * a + 3 * a * a, h11 = a * a * a - a * a;
    return h00 * s[k].first + h10 * kJitterDt * s[k].second + h01 * s[k + 1].first + h11 * kJitterDt * s[k + 1].second;
  }
  double rate(double t) const {
    if (s.size() < 2) return 0.0;
    const double u = std::clamp((t - t_first) / kJitterDt, 0.0, static_cast<double>(s.size() - 2));
    const auto k = static_cast<std::size_t>(u);
    const double a = u - static_cast<double>(k);
    return s[k].second + a * (s[k + 1].second - s[k].second);
  }
  double accel(double t) const {
    if (s.size() < 2) return 0.0;
    const double u = std::clamp((t - t_first) / kJitterDt, 0.0, static_cast<double>(s.size() - 2));
    const auto k = static_cast<std::size_t>(u);
    return (s[k + 1].second - s[k].second) / kJitterDt;
  }
};

struct Lift {
  double target = 0, from = 0, t_change = 0, tau = 0.3;
  double value(double t) const { return target + (from - target) * std::exp(-std::max(0.0, t - t_change) / tau); }
  double rate(double t) const { return -(from - target) / tau * std::exp(-std::max(0.0, t - t_change) / tau); }
};

Lift make_lift(const WorldConfig& c, double thrust, double from, double t_change) {
  Lift l;
  l.tau = c.lift_tau_s;
  l.from = from;
  l.t_change = t_change;
  const double r = c.airflow.hover_thrust > 0 ? thrust / c.airflow.hover_thrust : 0.0;
  l.target = c.platform.lift_at_hover_m * std::min(r, 1.5);
  return l;
}

// The immutable Motion handed to the IQ worker.
class Snapshot final : public Motion {
 public:
  Snapshot(Trajectory tr, JitterWindow pitch, JitterWindow vert, Lift lift, double h0, bool has_z, double below)
      : tr_(std::move(tr)),
        pitch_(std::move(pitch)),
        vert_(std::move(vert)),
        lift_(lift),
        h0_(h0),
        has_z_(has_z),
        below_(below) {}
  BodyState at(double t) const override {
    const KinematicState k = tr_.at(t);
    BodyState b;
    const double z_axis = has_z_ ? k.pos.z : 0.0;
    b.pos = {k.pos.x, 0.0, h0_ + below_ + z_axis + lift_.value(t) + vert_.value(t)};
    b.vel = {k.vel.x, 0.0, (has_z_ ? k.vel.z : 0.0) + lift_.rate(t) + vert_.rate(t)};
    b.acc = {k.acc.x, 0.0, (has_z_ ? k.acc.z : 0.0) + vert_.accel(t)};
    b.pitch = pitch_.value(t);
    b.pitch_rate = pitch_.rate(t);
    b.pitch_acc = pitch_.accel(t);
    return b;
  }

 private:
  Trajectory tr_;
  JitterWindow pitch_, vert_;
  Lift lift_;
  double h0_;
  bool has_z_;
  double below_;
};

JitterWindow window_of(const std::deque<std::pair<double, double>>& s, double t_first, double t0, double t1) {
  JitterWindow w;
  if (s.empty()) return w;
  const auto i0 =
      static_cast<std::size_t>(std::clamp((t0 - t_first) / kJitterDt - 2, 0.0, static_cast<double>(s.size() - 1)));
  const auto i1 =
      static_cast<std::size_t>(std::clamp((t1 - t_first) / kJitterDt + 3, 0.0, static_cast<double>(s.size())));
  w.t_first = t_first + static_cast<double>(i0) * kJitterDt;
  w.s.assign(s.begin() + static_cast<std::ptrdiff_t>(i0),
             s.begin() + static_cast<std::ptrdiff_t>(std::max(i0 + 1, i1)));
  return w;
}

}  // namespace

WorldConfig world_config_from_json(const nlohmann::json& j, const std::string& origin, const std::string& base_dir) {
  JsonReader r(j, origin, "world");
  r.only({"height_m", "has_z", "surface", "layout", "surfaces_dir", "air", "acoustics", "airflow", "platform",
          "lift_tau_s", "clocks"});
  WorldConfig c;
  c.height_m = r.number("height_m", c.height_m, 0.05, 5.0);
  c.has_z = r.boolean("has_z", c.has_z);
  c.surface = r.string("surface", c.surface);
  namespace fs = std::filesystem;
  c.surfaces_dir = (fs::path(base_dir) / r.string("surfaces_dir", "surfaces")).lexically_normal().string();
  if (r.has("layout")) {
    const auto& l = r.raw().at("layout");
    if (!l.is_array()) r.fail("layout", "must be an array of {x0_m, x1_m, surface}");
    for (std::size_t i = 0; i < l.size(); ++i) {
      JsonReader e(l[i], origin, r.where("layout[" + std::to_string(i) + "]"));
      e.only({"x0_m", "x1_m", "surface"});
      SurfaceSpan s{e.number("x0_m", -10, 10), e.number("x1_m", -10, 10), e.string("surface")};
      if (!(s.x1 > s.x0)) e.fail("x1_m", "must be greater than x0_m");
      c.layout.push_back(s);
    }
  }
  if (auto a = r.object("air")) {
    a->only({"temperature_c", "humidity_pct", "pressure_kpa"});
    c.air.temperature_c = a->number("temperature_c", c.air.temperature_c, -20, 50);
    c.air.humidity_pct = a->number("humidity_pct", c.air.humidity_pct, 0, 100);
    c.air.pressure_kpa = a->number("pressure_kpa", c.air.pressure_kpa, 50, 120);
  }
  if (auto a = r.object("acoustics")) read_acoustics(*a, c.acoustics);
  if (auto a = r.object("airflow")) read_airflow(*a, c.airflow);
  if (auto p = r.object("platform")) read_platform(*p, c.platform);
  c.lift_tau_s = r.number("lift_tau_s", c.lift_tau_s, 0.001, 10);
  if (auto k = r.object("clocks")) {
    for (auto it = k->raw().begin(); it != k->raw().end(); ++it) {
      JsonReader d(it.value(), origin, k->where(it.key()));
      d.only({"offset_s", "drift_ppm", "jitter_us"});
      c.clocks[it.key()] = {d.number("offset_s", 0, -1e6, 1e6), d.number("drift_ppm", 0, -1000, 1000),
                            d.number("jitter_us", 0, 0, 1e5) * 1e-6};
    }
  }
  return c;
}

World::World(WorldConfig cfg, uint64_t seed)
    : cfg_(std::move(cfg)),
      default_surface_(cfg_.surface),
      rng_pitch_(hash_seed(seed, 41)),
      rng_vert_(hash_seed(seed, 42)),
      seed_(seed) {
  surface(default_surface_);  // fail early on a bad name
  for (const auto& s : cfg_.layout) surface(s.surface);
}

const Surface& World::surface(const std::string& name) {
  auto it = surfaces_.find(name);
  if (it != surfaces_.end()) return it->second;
  const auto path = cfg_.surfaces_dir + "/" + name + ".json";
  std::error_code ec;  // not the throwing overload: a name too long for the filesystem is just unknown
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error("unknown surface '" + name + "' (no " + path + ")");
  return surfaces_.emplace(name, load_surface(path)).first->second;
}

void World::set_default_surface(const std::string& name) {
  surface(name);
  default_surface_ = name;
}

std::string World::surface_at(double x) const {
  for (const auto& s : cfg_.layout)
    if (x >= s.x0 && x < s.x1) return s.surface;
  return default_surface_;
}

DeviceClock& World::clock(const std::string& device) {
  auto it = clocks_.find(device);
  if (it == clocks_.end()) {
    uint64_t salt = 0;
    for (char ch : device) salt = salt * 131 + static_cast<unsigned char>(ch);
    const auto p = cfg_.clocks.count(device) ? cfg_.clocks.at(device) : DeviceClockParams{};
    it = clocks_.emplace(device, DeviceClock(p, hash_seed(seed_, 51, salt))).first;
  }
  return it->second;
}

double World::lift(double t) const {
  return make_lift(cfg_, thrust_, lift_at_change_, thrust_t_).value(t);
}

void World::set_thrust(double t, double thrust) {
  lift_at_change_ = lift(t);
  thrust_t_ = t;
  const double next = std::clamp(thrust, 0.0, 1.0);
  if (thrust_ > 0 && next == 0) stopped_t_ = t;
  thrust_ = next;
}

void World::advance_jitter(Jitter& j, double t, double f0, double rate_rms, Rng& rng) {
  const double w0 = 2 * std::numbers::pi * f0;
  const double r = cfg_.airflow.hover_thrust > 0 ? thrust_ / cfg_.airflow.hover_thrust : 0.0;
  const double drive = rate_rms * r * std::sqrt(4 * kZeta * w0);
  if (j.samples.empty()) {
    j.t_first = std::floor(t / kJitterDt) * kJitterDt - 0.05;
    j.t = j.t_first;
    j.samples.emplace_back(0.0, 0.0);
  }
  const int sub = 10;
  const double h = kJitterDt / sub;
  while (j.t < t + 0.05) {  // keep 50 ms ahead so a record's window is always covered
    for (int s = 0; s < sub; ++s) {
      const double a = -2 * kZeta * w0 * j.v - w0 * w0 * j.x;
      j.v += a * h + drive * rng.normal() * std::sqrt(h);
      j.x += j.v * h;
    }
    j.t += kJitterDt;
    j.samples.emplace_back(j.x, j.v);
  }
  while (j.samples.size() > static_cast<std::size_t>(kHistoryS / kJitterDt)) {
    j.samples.pop_front();
    j.t_first += kJitterDt;
  }
}

BodyState World::body(double t) {
  return snapshot(t, t)->at(t);
}

std::shared_ptr<const Motion> World::snapshot(double t0, double t1) {
  advance_jitter(pitch_, t1, cfg_.platform.pitch_f0_hz, cfg_.platform.pitch_rate_rms_at_hover, rng_pitch_);
  advance_jitter(vertical_, t1, cfg_.platform.vz_f0_hz, cfg_.platform.vz_rms_at_hover_mps, rng_vert_);
  stand_.trim_before(t0 - kHistoryS);
  const Lift l = make_lift(cfg_, thrust_, lift_at_change_, thrust_t_);
  return std::make_shared<Snapshot>(stand_.snapshot(t0, t1), window_of(pitch_.samples, pitch_.t_first, t0, t1),
                                    window_of(vertical_.samples, vertical_.t_first, t0, t1), l, cfg_.height_m,
                                    cfg_.has_z, cfg_.platform.sensor_below_com_m);
}

Truth World::truth(double t) {
  Truth tr;
  tr.t = t;
  tr.body = body(t);
  tr.sensor_height_m = tr.body.pos.z - cfg_.platform.sensor_below_com_m;
  tr.thrust = thrust_;
  tr.surface = surface_at(tr.body.pos.x);
  tr.temperature_c = cfg_.air.temperature_c;
  tr.humidity_pct = cfg_.air.humidity_pct;
  return tr;
}

std::vector<SensorSpec> World::sensors() const {
  const double a = cfg_.platform.baseline_m, d = -cfg_.platform.sensor_below_com_m;
  return {SensorSpec{0, {-a / 2, 0, d}}, SensorSpec{1, {a / 2, 0, d}}};
}

}  // namespace rig::sim
