#include "rig/sweep/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "protocols/json_fields.hpp"
#include "protocols/redswallow.hpp"

namespace rig::sweep {
using protocols::JsonReader;

namespace {

std::string fmt(double v, int prec = 2) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(prec);
  o << v;
  return o.str();
}

Limit read_limit(const JsonReader& r, const std::string& key) {
  auto o = r.object(key);
  o->only({"pass", "marginal"});
  Limit l{o->number("pass", 0, 1e9), o->number("marginal", 0, 1e9)};
  if (l.marginal < l.pass) o->fail("marginal", "must be at least 'pass'");
  return l;
}

}  // namespace

nlohmann::json PointSpec::to_json() const {
  return {{"index", index},         {"surface", surface}, {"height_m", height_m},
          {"speed_mps", speed_mps}, {"thrust", thrust},   {"repeat", repeat}};
}

namespace {

// "axes" (the product of every axis, repeats innermost) or "points" (each with its repeats).
void read_points(JsonReader& r, const nlohmann::json& j, const std::string& origin, Sweep& s) {
  if (auto a = r.object("axes")) {
    a->only({"surface", "height_m", "speed_mps", "thrust", "repeat"});
    const auto surfaces = a->strings("surface");
    const auto heights = a->numbers("height_m", 0.05, 5);
    const auto speeds = a->numbers("speed_mps", 0.01, 5);
    const auto thrusts = a->has("thrust") ? a->numbers("thrust", 0, 1) : std::vector<double>{0.0};
    const int repeat = static_cast<int>(a->number("repeat", 1, 1, 1000));
    if (surfaces.empty() || heights.empty() || speeds.empty() || thrusts.empty())
      a->fail("", "every axis needs at least one value");
    int idx = 0;
    for (const auto& su : surfaces)
      for (double h : heights)
        for (double v : speeds)
          for (double t : thrusts)
            for (int k = 0; k < repeat; ++k) s.points.push_back({idx++, su, h, v, t, k});
  } else {
    const auto& pts = j.at("points");
    if (!pts.is_array() || pts.empty()) r.fail("points", "must be a non-empty array");
    for (std::size_t i = 0; i < pts.size(); ++i) {
      JsonReader p(pts[i], origin, "points[" + std::to_string(i) + "]");
      p.only({"surface", "height_m", "speed_mps", "thrust", "repeat"});
      const int rep = static_cast<int>(p.number("repeat", 1, 1, 1000));
      const PointSpec base{0,
                           p.string("surface"),
                           p.number("height_m", 0.05, 5),
                           p.number("speed_mps", 0.01, 5),
                           p.number("thrust", 0, 0, 1),
                           0};
      for (int k = 0; k < rep; ++k) {
        PointSpec q = base;
        q.index = static_cast<int>(s.points.size());
        q.repeat = k;
        s.points.push_back(q);
      }
    }
  }
}

void read_profile(JsonReader& r, Sweep& s) {
  if (auto p = r.object("profile")) {
    p->only({"x_from_mm", "x_to_mm", "legs", "settle_s", "static_s"});
    s.profile.x_from_mm = p->number("x_from_mm", -10000, 0);
    s.profile.x_to_mm = p->number("x_to_mm", -10000, 0);
    if (std::abs(s.profile.x_to_mm - s.profile.x_from_mm) < 20)
      p->fail("x_to_mm", "must be at least 20 mm from x_from_mm");
    s.profile.legs = static_cast<int>(p->number("legs", s.profile.legs, 1, 1000));
    s.profile.settle_s = p->number("settle_s", s.profile.settle_s, 0, 600);
    s.profile.static_s = p->number("static_s", s.profile.static_s, 0.2, 600);
  } else {
    r.fail("profile", "is required");
  }
}

void read_pulses(JsonReader& r, Sweep& s) {
  if (auto p = r.object("pulses")) {
    p->only({"odr_div", "samples", "first", "count", "mode", "schedule"});
    s.pulses.odr_div = static_cast<int>(p->number("odr_div", 2, 0, 8));
    if (s.pulses.odr_div != 0 && s.pulses.odr_div != 2 && s.pulses.odr_div != 4 && s.pulses.odr_div != 8) {
      p->fail("odr_div", "must be 2, 4 or 8, or 0 for the fastest that fits the echo");
    }
    s.pulses.samples = static_cast<int>(p->number("samples", s.pulses.samples, 16, 340));
    s.pulses.first = static_cast<int>(p->number("first", 0, 0, 339));
    s.pulses.count = static_cast<int>(p->number("count", 0, 0, 340));
    if (s.pulses.first + s.pulses.count > s.pulses.samples) p->fail("count", "first + count exceeds samples");
    const std::string mode = p->string("mode", "binary");
    if (mode != "binary" && mode != "text") p->fail("mode", "must be 'binary' or 'text'");
    s.pulses.binary = mode == "binary";
    const std::string sch = p->string("schedule", "interleaved");
    if (sch != "interleaved" && sch != "sequential") p->fail("schedule", "must be 'interleaved' or 'sequential'");
    s.pulses.interleave = sch == "interleaved";
  }
}

void read_limits(JsonReader& r, const std::string& origin, Sweep& s) {
  if (auto l = r.object("limits")) {
    for (auto it = l->raw().begin(); it != l->raw().end(); ++it) {
      const std::string m = it.key();
      if (m != "paper" && m != "batrig" && m != "flow" && m != "onboard") {
        l->fail(m, "is not a method (paper, batrig, flow, onboard)");
      }
      JsonReader ml(it.value(), origin, l->where(m));
      ml.only({"mse", "abs_bias", "std", "rejection_rate"});
      MethodLimits lim;
      if (ml.has("mse")) lim.mse = read_limit(ml, "mse");
      if (ml.has("abs_bias")) lim.abs_bias = read_limit(ml, "abs_bias");
      if (ml.has("std")) lim.std = read_limit(ml, "std");
      if (ml.has("rejection_rate")) lim.rejection_rate = read_limit(ml, "rejection_rate");
      s.limits[m] = lim;
    }
  }
}

}  // namespace

Sweep sweep_from_json(const nlohmann::json& j, const std::string& origin) {
  JsonReader r(j, origin);
  r.only({"name", "description", "axes", "points", "profile", "pulses", "estimator", "limits", "on_fault",
          "changeover_estimate_s", "kind"});
  Sweep s;
  s.origin = origin;
  s.source = j;
  s.name = r.string("name");
  s.description = r.string("description", "");
  if (r.has("axes") == r.has("points")) r.fail("axes", "give either 'axes' or 'points', not both or neither");
  read_points(r, j, origin, s);
  if (s.points.size() > 10000) r.fail("axes", "expands to more than 10 000 points");
  read_profile(r, s);
  read_pulses(r, s);
  if (auto e = r.object("estimator")) {
    e->only({"min_coherence", "max_speed_mps"});
    s.min_coherence = e->number("min_coherence", s.min_coherence, 0, 1);
    s.max_speed_mps = e->number("max_speed_mps", s.max_speed_mps, 0.1, 10);
  }
  read_limits(r, origin, s);
  const std::string pol = r.string("on_fault", "pause");
  if (pol != "pause" && pol != "skip" && pol != "abort") r.fail("on_fault", "must be pause, skip or abort");
  s.on_fault = pol == "pause" ? FaultPolicy::kPause : pol == "skip" ? FaultPolicy::kSkip : FaultPolicy::kAbort;
  s.changeover_estimate_s = r.number("changeover_estimate_s", s.changeover_estimate_s, 0, 3600);
  s.kind = r.string("kind", "test");
  if (s.kind != "test" && s.kind != "calibration") r.fail("kind", "must be test or calibration");
  return s;
}

Sweep load_sweep(const std::string& path) {
  return sweep_from_json(protocols::read_json_file(path), path);
}

double leg_duration(double d, double v, double a) {
  if (d <= 0) return 0;
  const double vp = std::min(v, std::sqrt(d * a));
  return 2 * vp / a + (d - vp * vp / a) / vp;
}

Plan plan(const Sweep& s, const Bench& b, const std::string& start_surface, double start_height) {
  Plan p;
  // Group by surface in order of first appearance; within a surface walk the heights up, then
  // down on the next surface (snake), so a manual height change is saved at each surface swap.
  std::vector<std::string> surfaces;
  for (const auto& q : s.points)
    if (std::find(surfaces.begin(), surfaces.end(), q.surface) == surfaces.end()) surfaces.push_back(q.surface);
  if (auto it = std::find(surfaces.begin(), surfaces.end(), start_surface); it != surfaces.end()) {
    std::rotate(surfaces.begin(), it, it + 1);  // start on the surface already mounted
  }
  bool ascending = true;
  for (const auto& su : surfaces) {
    std::vector<PointSpec> group;
    for (const auto& q : s.points)
      if (q.surface == su) group.push_back(q);
    std::stable_sort(group.begin(), group.end(), [&](const PointSpec& x, const PointSpec& y) {
      if (x.height_m != y.height_m) return ascending ? x.height_m < y.height_m : x.height_m > y.height_m;
      if (x.thrust != y.thrust) return x.thrust < y.thrust;
      if (x.speed_mps != y.speed_mps) return x.speed_mps < y.speed_mps;
      return x.repeat < y.repeat;
    });
    ascending = !ascending;
    p.order.insert(p.order.end(), group.begin(), group.end());
  }
  std::string surface = start_surface;
  double height = start_height;
  const double dist_m = std::abs(s.profile.x_to_mm - s.profile.x_from_mm) / 1000;
  const auto& st = b.stand;
  for (std::size_t i = 0; i < p.order.size(); ++i) {
    const auto& q = p.order[i];
    Changeover c{i, {}};
    if (q.surface != surface) c.actions.push_back("swap the surface: " + surface + " → " + q.surface);
    if (std::abs(q.height_m - height) > 1e-6) {
      if (!st.has_z) c.actions.push_back("set the height by hand: " + fmt(height) + " → " + fmt(q.height_m) + " m");
    }
    if (!c.actions.empty()) p.changeovers.push_back(c);
    surface = q.surface;
    height = q.height_m;
    const std::string where = "point " + std::to_string(q.index) + " (" + q.surface + ", " + fmt(q.height_m) + " m, " +
                              fmt(q.speed_mps) + " m/s, thrust " + fmt(q.thrust) + ")";
    if (q.speed_mps > st.max_speed_mps)
      p.problems.push_back(where + ": speed above the stand's " + fmt(st.max_speed_mps) + " m/s");
    if (q.thrust > b.drone.max_thrust)
      p.problems.push_back(where + ": thrust above the bench limit " + fmt(b.drone.max_thrust));
    if (st.has_z) {
      const double z = st.z_min_mm + (q.height_m - st.height_at_z_min_m) * st.z_mm_per_m;
      if (z < st.z_min_mm - 1e-6 || z > st.z_max_mm + 1e-6) {
        p.problems.push_back(where + ": height needs Z " + fmt(z, 1) + " mm, outside [" + fmt(st.z_min_mm, 1) + ", " +
                             fmt(st.z_max_mm, 1) + "]");
      }
    }
    const double legs = s.profile.legs * leg_duration(dist_m, q.speed_mps, st.accel_mps2);
    p.point_duration_s.push_back(s.profile.static_s + s.profile.settle_s + legs + 2.0);  // + spin up/down, approach
  }
  for (double x : {s.profile.x_from_mm, s.profile.x_to_mm}) {
    if (x < st.x_min_mm || x > st.x_max_mm) {
      p.problems.push_back("profile: X " + fmt(x, 1) + " mm is outside the bench's soft limits [" +
                           fmt(st.x_min_mm, 1) + ", " + fmt(st.x_max_mm, 1) + "]");
    }
  }
  for (double d : p.point_duration_s) p.duration_s += d;
  p.duration_s += static_cast<double>(p.changeovers.size()) * s.changeover_estimate_s;
  return p;
}

nlohmann::json Plan::to_json() const {
  nlohmann::json j;
  j["ok"] = ok();
  j["duration_s"] = duration_s;
  j["problems"] = problems;
  j["order"] = nlohmann::json::array();
  for (std::size_t i = 0; i < order.size(); ++i) {
    auto o = order[i].to_json();
    o["estimated_s"] = point_duration_s[i];
    j["order"].push_back(o);
  }
  j["changeovers"] = nlohmann::json::array();
  for (const auto& c : changeovers) j["changeovers"].push_back({{"before", c.before}, {"actions", c.actions}});
  return j;
}

const char* to_string(Verdict v) {
  switch (v) {
    case Verdict::kPass:
      return "pass";
    case Verdict::kMarginal:
      return "marginal";
    case Verdict::kFail:
      return "fail";
  }
  return "?";
}

Verdict grade(double value, const Limit& l) {
  if (!std::isfinite(value)) return Verdict::kFail;
  if (value <= l.pass) return Verdict::kPass;
  return value <= l.marginal ? Verdict::kMarginal : Verdict::kFail;
}

int effective_odr_div(const PulseSpec& p, double height_m) {
  if (p.odr_div != 0) return p.odr_div;
  for (int n : {2, 4, 8}) {
    const double echo = 2 * height_m / protocols::kRsSoundSpeedMps * protocols::kRsNominalFopHz / n;
    if (static_cast<int>(echo) + 40 <= protocols::kRsMaxSamples) return n;
  }
  return 8;
}

}  // namespace rig::sweep
