#include "rig/api/queries.hpp"

#include <cmath>
#include <cstring>
#include <map>

#include "protocols/redswallow.hpp"
#include "query_params.hpp"
#include "rig/api/csv.hpp"
#include "rig/storage/run_writer.hpp"

namespace rig::api {

namespace {

std::string export_json(storage::Db& db, int64_t run) {
  auto out = get_run(db, run);
  for (auto& p : out["points"]) {
    p["estimates"] =
        storage::query_rows(db,
                            "SELECT seq, t, v_truth, v_paper, v_raw, v, coherence, snr_db, height_m, reject, "
                            "paper_reject, phase_a, phase_b FROM estimates WHERE point_id = ? ORDER BY t",
                            {p["id"].get<int64_t>()});
  }
  return out.dump();
}

std::string export_csv(storage::Db& db, int64_t run) {
  run_row(db, run);
  std::string o =
      "run,point,surface,height_m,speed_mps,thrust,repeat,t_host_s,v_truth,v_paper,v_raw,v,coherence,snr_db,"
      "height_est_m,reject,paper_reject,point_status";
  o += kCsvRecordEnd;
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
    o += std::to_string(run) + "," + std::to_string(e.integer(0)) + "," + csv_field(e.text(1));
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
  }
  return o;
}

// The kit's measured operating frequencies of the run, per sensor id.
std::map<int, uint32_t> run_fop(storage::Db& db, int64_t run) {
  std::map<int, uint32_t> fop;
  storage::Statement q(db, "SELECT sensor_id, fop_hz FROM run_sensors WHERE run_id = ?");
  q.bind(1, run);
  while (q.step()) fop[static_cast<int>(q.integer(0))] = static_cast<uint32_t>(q.integer(1));
  return fop;
}

std::string export_rslog(storage::Db& db, int64_t run) {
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
  }
  return out;
}

}  // namespace

std::string export_run(storage::Db& db, int64_t run, const std::string& format, std::string& content_type) {
  if (format == "json") {
    content_type = "application/json";
    return export_json(db, run);
  }
  if (format == "csv") {
    content_type = "text/csv; charset=utf-8";
    return export_csv(db, run);
  }
  if (format == "rslog") {
    content_type = "text/plain; charset=utf-8";
    return export_rslog(db, run);
  }
  throw ApiError(400, "'format' must be csv, json or rslog", "format");
}

}  // namespace rig::api
