#include "rig/calibration/record.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <stdexcept>

#include "rig/analysis/velocity_formulas.hpp"
#include "rig/core/time.hpp"
#include "rig/storage/statement.hpp"

namespace rig::calibration {
namespace {

using analysis::wrap_pi;
using nlohmann::json;

/// Mean and standard error of the mean over per-point values (null uncertainty for one point).
json mean_value(const std::vector<double>& xs, const std::vector<int64_t>& points) {
  const double n = static_cast<double>(xs.size());
  double m = 0;
  for (double x : xs) m += x / n;
  double ss = 0;
  for (double x : xs) ss += (x - m) * (x - m);
  const json u = xs.size() > 1 ? json(std::sqrt(ss / (n - 1) / n)) : json();
  return {{"value", m}, {"uncertainty", u}, {"n", xs.size()}, {"points", points}};
}

/// Circular mean of angles and the standard error from their circular spread.
json circular_value(const std::vector<double>& xs, const std::vector<int64_t>& points) {
  std::complex<double> s = 0;
  for (double x : xs) s += std::polar(1.0, x);
  const double n = static_cast<double>(xs.size());
  const double r = std::min(1.0, std::abs(s) / n);
  // The circular spread √(−2 ln R̄) with n − 1 in place of n, as the linear mean_value does.
  const json u = xs.size() > 1 ? json(std::sqrt(-2 * std::log(std::max(r, 1e-12)) / (n - 1))) : json();
  return {{"value", std::arg(s)}, {"uncertainty", u}, {"n", xs.size()}, {"points", points}};
}

struct PointRow {
  int64_t id = 0;
  double height_m = 0, speed_mps = 0, thrust = 0;
  std::optional<double> phi0_b, phi0_p;
};

std::vector<PointRow> done_points(storage::Db& db, int64_t run) {
  std::vector<PointRow> out;
  storage::Statement q(db, "SELECT id, params_json, calib_json FROM points WHERE run_id = ? AND status = 'done'");
  q.bind(1, run);
  while (q.step()) {
    const json prm = json::parse(q.text(1), nullptr, false);
    const json cal = q.is_null(2) ? json() : json::parse(q.text(2), nullptr, false);
    PointRow p;
    p.id = q.integer(0);
    p.height_m = prm.value("height_m", 0.0);
    p.speed_mps = prm.value("speed_mps", 0.0);
    p.thrust = prm.value("thrust", 0.0);
    if (cal.is_object() && cal.value("source", "") == "static_lead") {
      if (cal["phi0_batrig_rad"].is_number()) p.phi0_b = cal["phi0_batrig_rad"].get<double>();
      if (cal["phi0_paper_rad"].is_number()) p.phi0_p = cal["phi0_paper_rad"].get<double>();
    }
    out.push_back(p);
  }
  return out;
}

// φ0 per height and motors, from each point's own static lead.
json phi0_values(const std::vector<PointRow>& pts) {
  std::map<std::pair<long, bool>, std::vector<const PointRow*>> groups;
  for (const auto& p : pts)
    if (p.phi0_b && p.phi0_p) groups[{std::lround(p.height_m * 1000), p.thrust > 0}].push_back(&p);
  json out = json::array();
  for (const auto& [key, g] : groups) {
    std::vector<double> b, pa;
    std::vector<int64_t> ids;
    for (const auto* p : g) {
      b.push_back(*p->phi0_b);
      pa.push_back(*p->phi0_p);
      ids.push_back(p->id);
    }
    out.push_back({{"height_m", static_cast<double>(key.first) / 1000},
                   {"motors", key.second ? "on" : "off"},
                   {"batrig_rad", circular_value(b, ids)},
                   {"paper_rad", circular_value(pa, ids)}});
  }
  return out;
}

// Per moving point, the least-squares slope of truth over batrig_raw through the origin.
std::optional<double> point_slope(storage::Db& db, int64_t point) {
  storage::Statement q(db,
                       "SELECT v_raw, v_truth FROM estimates WHERE point_id = ? AND reject = '' AND v_raw IS NOT NULL "
                       "AND v_truth IS NOT NULL AND abs(v_truth) > 0.05");
  q.bind(1, point);
  double sxy = 0, sxx = 0;
  int n = 0;
  while (q.step()) {
    const double x = q.num(0), y = q.num(1);
    sxy += x * y;
    sxx += x * x;
    ++n;
  }
  if (n < 10 || sxx <= 0) return std::nullopt;
  return sxy / sxx;
}

json identity(storage::Db& db, int64_t run, const json& prov) {
  json sensors = json::object();
  storage::Statement s(db, "SELECT sensor_id, fop_hz FROM run_sensors WHERE run_id = ? ORDER BY sensor_id");
  s.bind(1, run);
  while (s.step()) sensors[std::to_string(s.integer(0))] = {{"fop_hz", s.integer(1)}};
  std::string firmware;
  storage::Statement f(db,
                       "SELECT json_extract(detail_json, '$.evalkit_firmware') FROM events WHERE run_id = ? AND "
                       "json_extract(detail_json, '$.evalkit_firmware') IS NOT NULL ORDER BY id DESC LIMIT 1");
  f.bind(1, run);
  if (f.step()) firmware = f.text(0);
  return {{"sensor_model", prov.value("sensor_model", "")}, {"kit_firmware", firmware}, {"sensors", sensors}};
}

json fop_values(const json& ident) {
  json out = json::object();
  for (const auto& [id, s] : ident["sensors"].items())
    out[id] = {{"value", s["fop_hz"]}, {"uncertainty", nullptr}, {"n", 1}, {"points", json::array()}};
  return out;
}

// A value per done point of the run ((point_id, value) rows of `sql`, which binds the run), then
// their mean with its standard error; null when no point has one.
json per_point_mean(storage::Db& db, int64_t run, const char* sql) {
  std::vector<double> v;
  std::vector<int64_t> ids;
  storage::Statement q(db, sql);
  q.bind(1, run);
  while (q.step()) {
    ids.push_back(q.integer(0));
    v.push_back(q.num(1));
  }
  return v.empty() ? json() : mean_value(v, ids);
}

json kit_drift(storage::Db& db, int64_t run) {
  return per_point_mean(db, run,
                        "SELECT a.point_id, a.drift_ppm FROM alignment a JOIN points p ON p.id = a.point_id WHERE "
                        "p.run_id = ? AND p.status = 'done' AND a.device = 'evalkit' AND a.drift_ppm IS NOT NULL");
}

// Motive's latency (mid-exposure → transmit): each point's mean over its frames, then their mean.
json natnet_latency(storage::Db& db, int64_t run) {
  return per_point_mean(db, run,
                        "SELECT m.point_id, AVG(m.latency_s) FROM mocap m JOIN points p ON p.id = m.point_id WHERE "
                        "p.run_id = ? AND p.status = 'done' AND m.latency_s IS NOT NULL GROUP BY m.point_id");
}

// Velocity scale, phase sign and effective baseline from the moving points' slopes.
void scale_values(storage::Db& db, const std::vector<PointRow>& pts, const json& prov, json& values) {
  std::vector<double> k;
  std::vector<int64_t> ids;
  for (const auto& p : pts) {
    if (p.speed_mps <= 0) continue;
    if (auto s = point_slope(db, p.id)) {
      k.push_back(*s);
      ids.push_back(p.id);
    }
  }
  if (k.empty()) throw std::runtime_error("no moving point of the run has enough accepted pairs against mocap");
  json scale = mean_value(k, ids);
  const double m = scale["value"];
  const double sign = prov.value("phase_sign", 1.0) * (m < 0 ? -1 : 1);
  const double nominal = prov.value("baseline_m", 0.038);
  const double mag = std::abs(m);
  values["velocity_scale"] = scale;
  values["velocity_scale"]["value"] = mag;
  values["phase_sign"] = {{"value", sign},
                          {"evidence", "slope of mocap over batrig_raw " + std::to_string(m) + " over " +
                                           std::to_string(k.size()) + " moving points"}};
  json base = {{"value", nominal / mag}, {"nominal", nominal}, {"n", k.size()}, {"points", ids}};
  base["uncertainty"] =
      scale["uncertainty"].is_number() ? json(nominal / (mag * mag) * scale["uncertainty"].get<double>()) : json();
  values["baseline_m"] = base;
}

}  // namespace

json derive_record(storage::Db& db, int64_t run) {
  storage::Statement r(db, "SELECT bench_id, sweep_json, provenance_json, status FROM runs WHERE id = ?");
  r.bind(1, run);
  if (!r.step()) throw std::runtime_error("no run " + std::to_string(run));
  const std::string bench = r.text(0), status = r.text(3);
  const json sweep = json::parse(r.text(1), nullptr, false), prov = json::parse(r.text(2), nullptr, false);
  if (sweep.value("kind", "test") != "calibration")
    throw std::runtime_error("run " + std::to_string(run) + " is not a calibration sweep");
  if (status != "finished") throw std::runtime_error("run " + std::to_string(run) + " is " + status + ", not finished");
  const auto pts = done_points(db, run);
  json values = json::object();
  values["phi0"] = phi0_values(pts);
  if (values["phi0"].empty())
    throw std::runtime_error("run " + std::to_string(run) +
                             " has no point whose static lead gave a zero-velocity offset");
  scale_values(db, pts, prov, values);
  json ident = identity(db, run, prov);
  values["fop_hz"] = fop_values(ident);
  if (auto d = kit_drift(db, run); !d.is_null()) values["kit_clock_drift_ppm"] = d;
  json not_measured = {
      "ringdown: the readout window starts at the echo gate, so the ringdown samples are never stored; it needs "
      "a calibration point read out from sample 0"};
  if (auto l = natnet_latency(db, run); !l.is_null())
    values["natnet_latency_s"] = l;
  else
    not_measured.push_back("natnet_latency_s: the server's frames carry no transmit timestamp (NatNet < 3)");
  return {{"bench", bench},   {"created_at", iso_utc_now()}, {"source_run", run}, {"identity", ident},
          {"values", values}, {"not_measured", not_measured}};
}

std::string record_hash(const json& record) {
  json body = record;
  for (const char* k : {"id", "hash", "active", "activated_at", "activated_by"}) body.erase(k);
  const std::string text = body.dump();  // nlohmann's objects are sorted by key: canonical
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(text.data(), text.size(), md, &len, EVP_sha256(), nullptr);
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += hex[md[i] >> 4];
    out += hex[md[i] & 15];
  }
  return out;
}

namespace {

// φ0 for one method at `h` among the entries of one motors state: linear in height between the
// neighbours (on the circle: the second relative to the first), nearest outside.
std::optional<double> phi0_at(const std::vector<const json*>& entries, const char* method, double h) {
  if (entries.empty()) return std::nullopt;
  const json* lo = nullptr;
  const json* hi = nullptr;
  for (const json* e : entries) {
    const double eh = (*e)["height_m"];
    if (eh <= h && (!lo || eh > (*lo)["height_m"].get<double>())) lo = e;
    if (eh >= h && (!hi || eh < (*hi)["height_m"].get<double>())) hi = e;
  }
  auto val = [&](const json* e) { return (*e)[method]["value"].get<double>(); };
  if (!lo) return val(hi);
  if (!hi) return val(lo);
  const double h0 = (*lo)["height_m"], h1 = (*hi)["height_m"];
  if (h1 - h0 < 1e-9) return val(lo);
  const double a = val(lo), d = wrap_pi(val(hi) - a);
  return wrap_pi(a + d * (h - h0) / (h1 - h0));
}

}  // namespace

analysis::AppliedCalibration applied_for(const json& record, double height_m, bool motors_on) {
  analysis::AppliedCalibration a;
  a.id = record.value("id", int64_t{0});
  const json& v = record.at("values");
  std::vector<const json*> same, other;  // pointers into the record: never into a copy of it
  if (v.contains("phi0") && v["phi0"].is_array())
    for (const auto& e : v["phi0"]) (e.value("motors", "") == (motors_on ? "on" : "off") ? same : other).push_back(&e);
  const auto& use = same.empty() ? other : same;
  a.phi0_batrig_rad = phi0_at(use, "batrig_rad", height_m);
  a.phi0_paper_rad = phi0_at(use, "paper_rad", height_m);
  if (v.contains("phase_sign")) a.phase_sign = v["phase_sign"]["value"].get<double>();
  if (v.contains("baseline_m")) a.baseline_m = v["baseline_m"]["value"].get<double>();
  return a;
}

namespace {

void compare_value(const std::string& name, const json& a, const json& b, bool angle, json& out) {
  if (!a.is_object() || !b.is_object() || !a["value"].is_number() || !b["value"].is_number()) return;
  const double va = a["value"], vb = b["value"];
  const double delta = angle ? wrap_pi(vb - va) : vb - va;
  json d = {{"a", va}, {"b", vb}, {"delta", delta}, {"sigma", nullptr}, {"z", nullptr}};
  if (a["uncertainty"].is_number() && b["uncertainty"].is_number()) {
    const double ua = a["uncertainty"], ub = b["uncertainty"];
    const double s = std::sqrt(ua * ua + ub * ub);
    d["sigma"] = s;
    if (s > 0) d["z"] = delta / s;
  }
  out[name] = d;
}

}  // namespace

json compare(const json& a, const json& b) {
  json out = json::object();
  const json& va = a.at("values");
  const json& vb = b.at("values");
  for (const char* k : {"velocity_scale", "baseline_m", "kit_clock_drift_ppm", "natnet_latency_s"})
    compare_value(k, va.value(k, json()), vb.value(k, json()), false, out);
  // Named copies: items() of a temporary would outlive it.
  const json fa = va.value("fop_hz", json::object()), fb = vb.value("fop_hz", json::object());
  for (const auto& [id, f] : fa.items()) compare_value("fop_hz." + id, f, fb.value(id, json()), false, out);
  const json pa = va.value("phi0", json::array()), pb = vb.value("phi0", json::array());
  for (const auto& ea : pa) {
    for (const auto& eb : pb) {
      if (std::abs(ea.value("height_m", 0.0) - eb.value("height_m", 0.0)) > 1e-6 || ea["motors"] != eb["motors"])
        continue;
      char key[64];
      std::snprintf(key, sizeof key, "phi0 %.2f m motors %s", ea.value("height_m", 0.0),
                    ea.value("motors", "").c_str());
      compare_value(std::string(key) + " batrig_rad", ea["batrig_rad"], eb["batrig_rad"], true, out);
      compare_value(std::string(key) + " paper_rad", ea["paper_rad"], eb["paper_rad"], true, out);
    }
  }
  return out;
}

}  // namespace rig::calibration
