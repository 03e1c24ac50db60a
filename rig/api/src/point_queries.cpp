#include "rig/api/queries.hpp"

#include <cmath>
#include <cstring>
#include <map>

#include "protocols/redswallow.hpp"
#include "query_params.hpp"
#include "rig/sweep/sweep.hpp"

namespace rig::api {

nlohmann::json point_series(storage::Db& db, int64_t point, const Query& q) {
  only(q, {"max_points"});
  const auto max_points = static_cast<std::size_t>(to_int(q, "max_points", 5000, 10, 100000));
  auto p = storage::query_rows(db, "SELECT id, run_id, idx, params_json, status FROM points WHERE id = ?", {point});
  if (p.empty()) throw ApiError(404, "no point " + std::to_string(point));
  struct Col {
    std::vector<double> t, v;
  };
  std::map<std::string, Col> cols;
  std::vector<double> pt, pa, pb, pd;
  double t0 = INFINITY;
  {
    storage::Statement e(
        db, "SELECT t, v_paper, v, v_raw, phase_a, phase_b, paper_reject FROM estimates WHERE point_id = ? ORDER BY t");
    e.bind(1, point);
    while (e.step()) {
      const double t = e.num(0);
      t0 = std::min(t0, t);
      // The paper's method as the paper plots it: rejected estimates are gaps.
      const bool paper_ok = e.text(6) == "none" || e.text(6).empty();
      for (auto [name, i] : {std::pair{"paper", 1}, std::pair{"batrig", 2}, std::pair{"batrig_raw", 3}}) {
        const double v = e.num(i);
        if (std::isfinite(v) && (std::string(name) != "paper" || paper_ok)) {
          cols[name].t.push_back(t);
          cols[name].v.push_back(v);
        }
      }
      const double a = e.num(4), b = e.num(5);
      if (std::isfinite(a) && std::isfinite(b)) {
        pt.push_back(t);
        pa.push_back(a);
        pb.push_back(b);
        pd.push_back(std::remainder(a - b, 2 * M_PI));
      }
    }
  }
  {
    storage::Statement s(db, "SELECT kind, t, v FROM series WHERE point_id = ? ORDER BY kind, t");
    s.bind(1, point);
    while (s.step()) {
      auto& c = cols[s.text(0)];
      c.t.push_back(s.num(1));
      c.v.push_back(s.num(2));
      t0 = std::min(t0, s.num(1));
    }
  }
  if (!std::isfinite(t0)) t0 = 0;
  auto pack = [&](const std::vector<double>& t, std::initializer_list<const std::vector<double>*> vs,
                  std::initializer_list<const char*> names) {
    const std::size_t stride = std::max<std::size_t>(1, (t.size() + max_points - 1) / max_points);
    nlohmann::json o;
    o["t"] = nlohmann::json::array();
    for (std::size_t i = 0; i < t.size(); i += stride) o["t"].push_back(std::round((t[i] - t0) * 1e6) / 1e6);
    auto n = names.begin();
    for (const auto* v : vs) {
      auto& arr = o[*n++] = nlohmann::json::array();
      for (std::size_t i = 0; i < v->size(); i += stride) arr.push_back((*v)[i]);
    }
    o["stride"] = stride;
    o["n"] = t.size();
    return o;
  };
  nlohmann::json out = {{"point", point},
                        {"run", p[0]["run_id"]},
                        {"params", storage::json_or_null(p[0]["params_json"])},
                        {"status", p[0]["status"]},
                        {"t0_host_s", t0}};
  for (const char* name : {"truth", "paper", "batrig", "batrig_raw", "flow", "onboard"}) {
    const auto& c = cols[name];
    out["series"][name] = pack(c.t, {&c.v}, {"v"});
  }
  out["phases"] = pack(pt, {&pa, &pb, &pd}, {"a", "b", "diff"});
  return out;
}

namespace {

// The receiver's IQ rate f_op / ODR: its f_op from the point's stored kit header (nominal for a
// point recorded before schema v6), the ODR the point recorded with (the run's sweep's, the
// kit's default 2 if unset, or for 0 the one chosen for the point's height).
double sample_rate_hz(storage::Db& db, int64_t point, int64_t rx) {
  storage::Statement s(db,
                       "SELECT p.recording_json, r.sweep_json, json_extract(p.params_json, '$.height_m') "
                       "FROM points p JOIN runs r ON r.id = p.run_id WHERE p.id = ?");
  s.bind(1, point);
  double fop = protocols::kRsNominalFopHz;
  sweep::PulseSpec pulses;  // odr_div 2 unless the sweep says otherwise
  if (!s.step()) return fop / pulses.odr_div;
  const auto rec = nlohmann::json::parse(s.text(0), nullptr, false);
  if (rec.is_object() && rec.contains("header") && rec["header"].value("sensors", nlohmann::json()).is_array()) {
    for (const auto& sensor : rec["header"]["sensors"])
      if (sensor.value("id", -1) == rx && sensor.value("fop_hz", 0.0) > 0) fop = sensor["fop_hz"].get<double>();
  }
  const auto sweep = nlohmann::json::parse(s.text(1), nullptr, false);
  if (sweep.is_object() && sweep.contains("pulses") && sweep["pulses"].is_object()) {
    const auto& odr = sweep["pulses"].value("odr_div", nlohmann::json());
    if (odr.is_number_integer() && (odr == 0 || odr == 2 || odr == 4 || odr == 8)) pulses.odr_div = odr.get<int>();
  }
  return fop / sweep::effective_odr_div(pulses, s.is_null(2) ? 0.0 : s.num(2));
}

}  // namespace

nlohmann::json pulse_record(storage::Db& db, int64_t point, int64_t seq) {
  storage::Statement s(
      db, "SELECT tx, rx, kit_time_us, host_time, first_sample, iq FROM pulses WHERE point_id = ? AND seq = ?");
  s.bind(1, point).bind(2, seq);
  if (!s.step()) throw ApiError(404, "no pulse " + std::to_string(seq) + " in point " + std::to_string(point));
  const std::string iq = s.blob(5);
  nlohmann::json i = nlohmann::json::array(), q = i, mag = i, ph = i;
  for (std::size_t k = 0; k + 4 <= iq.size(); k += 4) {
    int16_t qq, ii;  // little-endian (Q, I) pairs, as SonicLib's ch_iq_sample_t
    std::memcpy(&qq, iq.data() + k, 2);
    std::memcpy(&ii, iq.data() + k + 2, 2);
    q.push_back(qq);
    i.push_back(ii);
    mag.push_back(std::round(std::hypot(double(ii), double(qq)) * 10) / 10);
    ph.push_back(std::round(std::atan2(double(qq), double(ii)) * 1e4) / 1e4);
  }
  return {{"point", point},
          {"seq", seq},
          {"tx", s.integer(0)},
          {"rx", s.integer(1)},
          {"kit_time_us", s.integer(2)},
          {"host_time", s.num(3)},
          {"first_sample", s.integer(4)},
          {"sample_rate_hz", sample_rate_hz(db, point, s.integer(1))},
          {"i", i},
          {"q", q},
          {"magnitude", mag},
          {"phase", ph}};
}

}  // namespace rig::api
