#include "api_queries.hpp"

#include <sqlite3.h>

#include <cmath>
#include <cstring>
#include <regex>
#include <set>
#include <variant>

#include "protocols/redswallow.hpp"

namespace rig::app::api {
namespace {

using Value = std::variant<std::monostate, int64_t, double, std::string>;

// A prepared statement with bound values; rows come out as JSON objects keyed by column name.
class Sql {
 public:
  Sql(storage::Db& db, const std::string& sql) : db_(db.handle()) {
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK)
      throw ApiError(500, std::string("query failed: ") + sqlite3_errmsg(db_));
  }
  ~Sql() { sqlite3_finalize(st_); }
  Sql(const Sql&) = delete;
  Sql& operator=(const Sql&) = delete;
  Sql& bind(const std::vector<Value>& vs) {
    for (std::size_t i = 0; i < vs.size(); ++i) bind(static_cast<int>(i + 1), vs[i]);
    return *this;
  }
  Sql& bind(int i, const Value& v) {
    if (std::holds_alternative<int64_t>(v)) sqlite3_bind_int64(st_, i, std::get<int64_t>(v));
    if (std::holds_alternative<double>(v)) sqlite3_bind_double(st_, i, std::get<double>(v));
    if (std::holds_alternative<std::string>(v)) {
      const auto& s = std::get<std::string>(v);
      sqlite3_bind_text(st_, i, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT);
    }
    if (std::holds_alternative<std::monostate>(v)) sqlite3_bind_null(st_, i);
    return *this;
  }
  bool step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) throw ApiError(500, std::string("query failed: ") + sqlite3_errmsg(db_));
    return false;
  }
  nlohmann::json row() const {
    nlohmann::json o = nlohmann::json::object();
    for (int i = 0; i < sqlite3_column_count(st_); ++i) o[sqlite3_column_name(st_, i)] = col(i);
    return o;
  }
  nlohmann::json col(int i) const {
    switch (sqlite3_column_type(st_, i)) {
      case SQLITE_INTEGER:
        return sqlite3_column_int64(st_, i);
      case SQLITE_FLOAT:
        return sqlite3_column_double(st_, i);
      case SQLITE_TEXT:
        return std::string(reinterpret_cast<const char*>(sqlite3_column_text(st_, i)));
      default:
        return nullptr;
    }
  }
  double num(int i) const { return sqlite3_column_type(st_, i) == SQLITE_NULL ? NAN : sqlite3_column_double(st_, i); }
  int64_t integer(int i) const { return sqlite3_column_int64(st_, i); }
  std::string text(int i) const {
    const auto* p = sqlite3_column_text(st_, i);
    return p ? reinterpret_cast<const char*>(p) : "";
  }
  std::string blob(int i) const {
    const void* p = sqlite3_column_blob(st_, i);
    return p ? std::string(static_cast<const char*>(p), static_cast<std::size_t>(sqlite3_column_bytes(st_, i))) : "";
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
};

nlohmann::json rows(storage::Db& db, const std::string& sql, const std::vector<Value>& args) {
  Sql q(db, sql);
  q.bind(args);
  nlohmann::json out = nlohmann::json::array();
  while (q.step()) out.push_back(q.row());
  return out;
}

int64_t to_int(const Query& q, const std::string& key, int64_t def, int64_t lo, int64_t hi) {
  auto it = q.find(key);
  if (it == q.end()) return def;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(it->second.c_str(), &end, 10);
  if (it->second.empty() || *end != '\0' || errno != 0 || v < lo || v > hi)
    throw ApiError(400, "'" + key + "' must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]",
                   key);
  return v;
}

double to_num(const std::string& key, const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v)) throw ApiError(400, "'" + key + "' must be a number", key);
  return v;
}

void only(const Query& q, const std::set<std::string>& allowed) {
  for (const auto& [k, v] : q) {
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ApiError(400, "unknown query parameter '" + k + "' (allowed: " + list + ")", k);
    }
  }
}

nlohmann::json parse_or_null(const nlohmann::json& v) {
  if (!v.is_string()) return v;
  auto j = nlohmann::json::parse(v.get<std::string>(), nullptr, false);
  return j.is_discarded() ? nlohmann::json(nullptr) : j;
}

nlohmann::json run_row(storage::Db& db, int64_t run) {
  auto r = rows(db,
                "SELECT id, created_at, finished_at, sweep_name, bench_id, status, outcome, resumed, config_json, "
                "provenance_json, sweep_json FROM runs WHERE id = ?",
                {run});
  if (r.empty()) throw ApiError(404, "no run " + std::to_string(run));
  auto o = r[0];
  for (const char* k : {"config_json", "provenance_json", "sweep_json"}) {
    std::string name(k);
    o[name.substr(0, name.size() - 5)] = parse_or_null(o[k]);
    o.erase(k);
  }
  return o;
}

const std::regex kIsoDate(R"(^\d{4}-\d{2}-\d{2}(T\d{2}:\d{2}(:\d{2})?Z?)?$)");

}  // namespace

nlohmann::json list_runs(storage::Db& db, const Query& q) {
  only(q, {"sweep", "bench", "status", "outcome", "surface", "height", "from", "to", "q", "limit", "cursor"});
  std::string where = "1=1";
  std::vector<Value> args;
  for (const char* k : {"sweep", "bench", "status", "outcome"}) {
    auto it = q.find(k);
    if (it == q.end()) continue;
    const std::string col = std::string(k) == "sweep" ? "sweep_name" : std::string(k) == "bench" ? "bench_id" : k;
    where += " AND " + col + " = ?";
    args.push_back(it->second);
  }
  if (auto it = q.find("status"); it != q.end()) {
    static const std::set<std::string> ok = {"running", "paused", "finished", "aborted"};
    if (!ok.count(it->second))
      throw ApiError(400, "'status' must be one of running, paused, finished, aborted", "status");
  }
  if (auto it = q.find("surface"); it != q.end()) {
    where +=
        " AND EXISTS (SELECT 1 FROM points p WHERE p.run_id = runs.id AND "
        "json_extract(p.params_json, '$.surface') = ?)";
    args.push_back(it->second);
  }
  if (auto it = q.find("height"); it != q.end()) {
    where +=
        " AND EXISTS (SELECT 1 FROM points p WHERE p.run_id = runs.id AND "
        "abs(json_extract(p.params_json, '$.height_m') - ?) <= 0.005)";
    args.push_back(to_num("height", it->second));
  }
  for (const char* k : {"from", "to"}) {
    auto it = q.find(k);
    if (it == q.end()) continue;
    if (!std::regex_match(it->second, kIsoDate))
      throw ApiError(400, "'" + std::string(k) + "' must be an ISO date (2026-12-01 or 2026-12-01T10:00:00Z)", k);
    std::string v = it->second;
    if (std::string(k) == "to" && v.size() == 10) v += "T99";  // a whole day, inclusive
    where += std::string(" AND created_at ") + (std::string(k) == "from" ? ">= ?" : "<= ?");
    args.push_back(v);
  }
  if (auto it = q.find("q"); it != q.end()) {
    std::string pat;
    for (char c : it->second) {
      if (c == '%' || c == '_' || c == '\\') pat += '\\';
      pat += c;
    }
    pat = "%" + pat + "%";
    where += " AND (";
    for (const char* col : {"sweep_name", "bench_id", "sweep_json", "config_json", "provenance_json"}) {
      where += std::string(col) + " LIKE ? ESCAPE '\\'" + (std::string(col) == "provenance_json" ? ")" : " OR ");
      args.push_back(pat);
    }
  }
  const int64_t limit = to_int(q, "limit", 50, 1, 500);
  if (q.count("cursor")) {
    where += " AND id < ?";
    args.push_back(to_int(q, "cursor", 0, 1, INT64_MAX));
  }
  args.push_back(limit + 1);
  auto list = rows(db,
                   "SELECT id, created_at, finished_at, sweep_name, bench_id, status, outcome, resumed, "
                   "(SELECT count(*) FROM points p WHERE p.run_id = runs.id AND p.status = 'done') AS points_done, "
                   "(SELECT count(*) FROM points p WHERE p.run_id = runs.id AND p.status = 'failed') AS points_failed, "
                   "(SELECT json_group_array(DISTINCT json_extract(p.params_json, '$.surface')) FROM points p "
                   " WHERE p.run_id = runs.id) AS surfaces "
                   "FROM runs WHERE " +
                       where + " ORDER BY id DESC LIMIT ?",
                   args);
  nlohmann::json out;
  out["next_cursor"] = nullptr;
  if (static_cast<int64_t>(list.size()) > limit) {
    list.erase(list.end() - 1);
    out["next_cursor"] = std::to_string(list.back()["id"].get<int64_t>());
  }
  for (auto& r : list) r["surfaces"] = parse_or_null(r["surfaces"]);
  out["runs"] = std::move(list);
  return out;
}

nlohmann::json get_run(storage::Db& db, int64_t run) {
  auto out = run_row(db, run);
  auto points =
      rows(db,
           "SELECT id, idx, params_json, status, outcome, reason, started_at, finished_at FROM points WHERE run_id = ? "
           "ORDER BY idx",
           {run});
  std::map<int64_t, std::size_t> by_id;
  for (std::size_t i = 0; i < points.size(); ++i) {
    auto& p = points[i];
    p["params"] = parse_or_null(p["params_json"]);
    p.erase("params_json");
    p["metrics"] = nlohmann::json::object();
    p["alignment"] = nlohmann::json::object();
    by_id[p["id"].get<int64_t>()] = i;
  }
  // Per-point child rows (metrics by method, alignment by device) under points[i][field][key].
  auto attach = [&](const std::string& sql, const char* field, const char* key) {
    for (auto& row : rows(db, sql, {run})) {
      const int64_t pid = row["point_id"];
      const std::string k = row[key];
      row.erase("point_id");
      row.erase(key);
      points[by_id[pid]][field][k] = std::move(row);
    }
  };
  attach(
      "SELECT m.point_id, m.method, m.n, m.rejected, m.mse, m.rmse, m.bias, m.std, m.mse_all, m.shift_s, m.verdict "
      "FROM metrics m JOIN points p ON p.id = m.point_id WHERE p.run_id = ?",
      "metrics", "method");
  attach(
      "SELECT a.point_id, a.device, a.offset_s, a.drift_ppm, a.residual_rms_s, a.n, a.poor FROM alignment a "
      "JOIN points p ON p.id = a.point_id WHERE p.run_id = ?",
      "alignment", "device");
  // The paper's table: mean MSE per method and surface over the done points.
  std::map<std::string, std::map<std::string, std::pair<double, int>>> acc;
  for (const auto& p : points) {
    if (p["status"] != "done" || !p["params"].is_object()) continue;
    const std::string surface = p["params"].value("surface", "?");
    for (const auto& [method, m] : p["metrics"].items()) {
      if (!m["mse"].is_number()) continue;
      auto& a = acc[method][surface];
      a.first += m["mse"].get<double>();
      ++a.second;
    }
  }
  nlohmann::json summary = nlohmann::json::object();
  for (const auto& [method, by] : acc)
    for (const auto& [s, a] : by) summary[method][s] = {{"mse", a.first / a.second}, {"points", a.second}};
  out["points"] = std::move(points);
  out["summary"] = std::move(summary);
  return out;
}

nlohmann::json run_events(storage::Db& db, int64_t run, const Query& q) {
  only(q, {"after_id", "limit"});
  run_row(db, run);  // 404 for an unknown run
  const int64_t after = to_int(q, "after_id", 0, 0, INT64_MAX), limit = to_int(q, "limit", 500, 1, 5000);
  auto ev =
      rows(db, "SELECT id, at, kind, who, detail_json FROM events WHERE run_id = ? AND id > ? ORDER BY id LIMIT ?",
           {run, after, limit});
  for (auto& e : ev) {
    e["detail"] = parse_or_null(e["detail_json"]);
    e.erase("detail_json");
  }
  return {{"run", run}, {"events", ev}};
}

nlohmann::json point_series(storage::Db& db, int64_t point, const Query& q) {
  only(q, {"max_points"});
  const auto max_points = static_cast<std::size_t>(to_int(q, "max_points", 5000, 10, 100000));
  auto p = rows(db, "SELECT id, run_id, idx, params_json, status FROM points WHERE id = ?", {point});
  if (p.empty()) throw ApiError(404, "no point " + std::to_string(point));
  struct Col {
    std::vector<double> t, v;
  };
  std::map<std::string, Col> cols;
  std::vector<double> pt, pa, pb, pd;
  double t0 = INFINITY;
  {
    Sql e(db,
          "SELECT t, v_paper, v, v_raw, phase_a, phase_b, paper_reject FROM estimates WHERE point_id = ? ORDER BY t");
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
    Sql s(db, "SELECT kind, t, v FROM series WHERE point_id = ? ORDER BY kind, t");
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
                        {"params", parse_or_null(p[0]["params_json"])},
                        {"status", p[0]["status"]},
                        {"t0_host_s", t0}};
  for (const char* name : {"truth", "paper", "batrig", "batrig_raw", "flow", "onboard"}) {
    const auto& c = cols[name];
    out["series"][name] = pack(c.t, {&c.v}, {"v"});
  }
  out["phases"] = pack(pt, {&pa, &pb, &pd}, {"a", "b", "diff"});
  return out;
}

nlohmann::json pulse_record(storage::Db& db, int64_t point, int64_t seq) {
  Sql s(db, "SELECT tx, rx, kit_time_us, host_time, first_sample, iq FROM pulses WHERE point_id = ? AND seq = ?");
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
          {"i", i},
          {"q", q},
          {"magnitude", mag},
          {"phase", ph}};
}

std::string export_run(storage::Db& db, int64_t run, const std::string& format, std::string& content_type) {
  if (format == "json") {
    auto out = get_run(db, run);
    for (auto& p : out["points"]) {
      p["estimates"] = rows(db,
                            "SELECT seq, t, v_truth, v_paper, v_raw, v, coherence, snr_db, height_m, reject, "
                            "paper_reject, phase_a, phase_b FROM estimates WHERE point_id = ? ORDER BY t",
                            {p["id"].get<int64_t>()});
    }
    content_type = "application/json";
    return out.dump();
  }
  if (format == "csv") {
    run_row(db, run);
    content_type = "text/csv; charset=utf-8";
    std::string o =
        "run,point,surface,height_m,speed_mps,thrust,repeat,t_host_s,v_truth,v_paper,v_raw,v,coherence,snr_db,"
        "height_est_m,reject,paper_reject\n";
    Sql e(db,
          "SELECT p.idx, json_extract(p.params_json,'$.surface'), json_extract(p.params_json,'$.height_m'), "
          "json_extract(p.params_json,'$.speed_mps'), json_extract(p.params_json,'$.thrust'), "
          "json_extract(p.params_json,'$.repeat'), e.t, e.v_truth, e.v_paper, e.v_raw, e.v, e.coherence, e.snr_db, "
          "e.height_m, e.reject, e.paper_reject FROM estimates e JOIN points p ON p.id = e.point_id "
          "WHERE p.run_id = ? ORDER BY p.idx, e.t");
    e.bind(1, run);
    char b[64];
    while (e.step()) {
      o += std::to_string(run) + "," + std::to_string(e.integer(0)) + "," + e.text(1);
      for (int i = 2; i <= 13; ++i) {
        const double v = e.num(i);
        if (std::isfinite(v)) {
          std::snprintf(b, sizeof b, ",%.9g", v);
          o += b;
        } else {
          o += ",";
        }
      }
      o += "," + e.text(14) + "," + e.text(15) + "\n";
    }
    return o;
  }
  if (format == "rslog") {
    run_row(db, run);
    content_type = "text/plain; charset=utf-8";
    // The kit's measured operating frequencies, from the run's start event.
    std::map<int, uint32_t> fop;
    {
      Sql ev(db, "SELECT detail_json FROM events WHERE run_id = ? AND detail_json LIKE '%measured_fop_hz%' LIMIT 1");
      ev.bind(1, run);
      if (ev.step()) {
        auto d = nlohmann::json::parse(ev.text(0), nullptr, false);
        if (d.is_object() && d.contains("measured_fop_hz"))
          for (const auto& [k, v] : d["measured_fop_hz"].items()) fop[std::stoi(k)] = v.get<uint32_t>();
      }
    }
    Sql s(db,
          "SELECT u.tx, u.rx, u.kit_time_us, u.first_sample, u.iq FROM pulses u JOIN points p ON p.id = u.point_id "
          "WHERE p.run_id = ? AND p.status = 'done' ORDER BY p.idx, u.seq");
    s.bind(1, run);
    std::string out;
    protocols::RsHeader h;
    bool header = false;
    uint32_t log_id = 0;
    while (s.step()) {
      protocols::RsRecord r;
      r.log_id = log_id++;
      r.tx_id = static_cast<int>(s.integer(0));
      r.rx_id = static_cast<int>(s.integer(1));
      r.time_s = protocols::rs_kit_time_s(static_cast<uint64_t>(s.integer(2)));
      const std::string iq = s.blob(4);
      r.iq.resize(iq.size() / sizeof(protocols::IqSample));
      std::memcpy(r.iq.data(), iq.data(), r.iq.size() * sizeof(protocols::IqSample));
      if (!header) {  // one header from the first record's window (the log format has one per file)
        for (int id : {r.tx_id, r.rx_id}) {
          if (h.sensor(id)) continue;
          protocols::RsSensorInfo si;
          si.id = id;
          si.fop_hz = fop.count(id) ? fop[id] : 0;
          si.first_skipped = static_cast<int>(s.integer(3));
          si.nb_samples = si.first_skipped + static_cast<int>(r.iq.size());
          si.range_cm =
              protocols::rs_range_labels(si.nb_samples * 343.0 / (si.fop_hz ? si.fop_hz / 2.0 : 87500.0) / 2 * 1000,
                                         si.nb_samples, si.first_skipped, 1);
          h.sensors.push_back(si);
        }
        rs_write_header(out, h);
        header = true;
      }
      rs_write_record(out, r);
    }
    return out;
  }
  throw ApiError(400, "'format' must be csv, json or rslog", "format");
}

}  // namespace rig::app::api
