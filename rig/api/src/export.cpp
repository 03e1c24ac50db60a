#include "rig/api/queries.hpp"

#include <cmath>
#include <cstring>
#include <map>

#include "html_report.hpp"
#include "junit.hpp"
#include "protocols/redswallow.hpp"
#include "query_params.hpp"
#include "rig/api/csv.hpp"
#include "rig/storage/run_writer.hpp"

namespace rig::api {

namespace {

// The run's JSON with each point's "estimates" streamed in place: every object is dumped with a
// placeholder where its big array goes, and the array is written between the two halves, so the
// output is byte for byte what dumping the whole document would give.
constexpr const char* kHole = "\u0001rigd-export-hole\u0001";

std::pair<std::string, std::string> split_at_hole(const nlohmann::json& j) {
  const std::string d = j.dump();
  const std::string hole = nlohmann::json(kHole).dump();
  const auto at = d.find(hole);
  return {d.substr(0, at), d.substr(at + hole.size())};
}

void export_json(storage::Db& db, int64_t run, ExportSink& out) {
  auto doc = get_run(db, run);
  nlohmann::json points = std::move(doc["points"]);
  doc["points"] = kHole;
  const auto [head, tail] = split_at_hole(doc);
  out.write(head);
  out.write("[");
  storage::Statement e(db,
                       "SELECT seq, t, v_truth, v_paper, v_raw, v, coherence, snr_db, height_m, reject, "
                       "paper_reject, phase_a, phase_b FROM estimates WHERE point_id = ? ORDER BY t");
  for (std::size_t i = 0; i < points.size(); ++i) {
    auto& p = points[i];
    p["estimates"] = kHole;
    const auto [ph, pt] = split_at_hole(p);
    out.write(i ? "," : "");
    out.write(ph);
    out.write("[");
    e.reset();
    e.bind(1, p["id"].get<int64_t>());
    for (bool first = true; e.step(); first = false) {
      if (!first) out.write(",");
      out.write(e.row().dump());
    }
    out.write("]");
    out.write(pt);
  }
  out.write("]");
  out.write(tail);
}

void export_csv(storage::Db& db, int64_t run, ExportSink& out) {
  run_row(db, run);
  std::string o =
      "run,point,surface,height_m,speed_mps,thrust,repeat,t_host_s,v_truth,v_paper,v_raw,v,coherence,snr_db,"
      "height_est_m,reject,paper_reject,point_status";
  o += kCsvRecordEnd;
  out.write(o);
  storage::Statement e(
      db,
      "SELECT p.idx, json_extract(p.params_json,'$.surface'), json_extract(p.params_json,'$.height_m'), "
      "json_extract(p.params_json,'$.speed_mps'), json_extract(p.params_json,'$.thrust'), "
      "json_extract(p.params_json,'$.repeat'), e.t, e.v_truth, e.v_paper, e.v_raw, e.v, e.coherence, e.snr_db, "
      "e.height_m, e.reject, e.paper_reject, p.status FROM estimates e JOIN points p ON p.id = e.point_id "
      "WHERE p.run_id = ? ORDER BY p.idx, e.t");
  e.bind(1, run);
  char b[64];
  while (e.step()) {
    o = std::to_string(run) + "," + std::to_string(e.integer(0)) + "," + csv_field(e.text(1));
    for (int i = 2; i <= 13; ++i) {
      const double v = e.num(i);
      if (std::isfinite(v)) {
        std::snprintf(b, sizeof b, ",%.9g", v);
        o += b;
      } else {
        o += ",";
      }
    }
    o +=
        "," + csv_field(e.text(14)) + "," + csv_field(e.text(15)) + "," + csv_field(e.text(16));  // invalid: not graded
    o += kCsvRecordEnd;
    out.write(o);
  }
}

// The kit's measured operating frequencies of the run, per sensor id.
std::map<int, uint32_t> run_fop(storage::Db& db, int64_t run) {
  std::map<int, uint32_t> fop;
  storage::Statement q(db, "SELECT sensor_id, fop_hz FROM run_sensors WHERE run_id = ?");
  q.bind(1, run);
  while (q.step()) fop[static_cast<int>(q.integer(0))] = static_cast<uint32_t>(q.integer(1));
  return fop;
}

void export_rslog(storage::Db& db, int64_t run, ExportSink& sink) {
  run_row(db, run);
  std::map<int, uint32_t> fop = run_fop(db, run);
  storage::Statement s(
      db,
      "SELECT u.tx, u.rx, u.kit_time_us, u.first_sample, u.iq FROM pulses u JOIN points p ON p.id = u.point_id "
      "WHERE p.run_id = ? AND p.status = 'done' ORDER BY p.idx, u.seq");
  s.bind(1, run);
  std::string out;
  protocols::RsHeader h;
  bool header = false;
  uint32_t log_id = 0;
  while (s.step()) {
    out.clear();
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
        // ODR divider 2 as rigd configures the kit; the nominal f_op when the run's is unknown.
        si.range_cm = protocols::rs_range_labels(
            protocols::rs_max_range_mm(si.nb_samples, si.fop_hz ? si.fop_hz : protocols::kRsNominalFopHz, 2),
            si.nb_samples, si.first_skipped, 1);
        h.sensors.push_back(si);
      }
      rs_write_header(out, h);
      header = true;
    }
    rs_write_record(out, r);
    sink.write(out);
  }
}

}  // namespace

std::string export_content_type(const std::string& format) {
  if (format == "json") return "application/json";
  if (format == "junit") return "application/xml";
  if (format == "html") return "text/html; charset=utf-8";
  if (format == "csv") return "text/csv; charset=utf-8";
  if (format == "rslog") return "text/plain; charset=utf-8";
  throw ApiError(400, "'format' must be csv, json, rslog, junit or html", "format");
}

void export_run(storage::Db& db, int64_t run, const std::string& format, ExportSink& out) {
  export_content_type(format);  // a bad format is a 400 before anything is read
  if (format == "json") export_json(db, run, out);
  if (format == "csv") export_csv(db, run, out);
  if (format == "rslog") export_rslog(db, run, out);
  if (format == "junit") out.write(junit_report(get_run(db, run)));  // a case per point × method: small
  if (format == "html") out.write(html_report(db, run));             // 400 samples per point at most
  out.finish();
}

}  // namespace rig::api
