#include "rig/storage/run_writer.hpp"

#include <optional>

#include "rig/storage/statement.hpp"

#include "rig/core/time.hpp"

namespace rig::storage {
namespace {

Result<RunInfo> reopen_run(Db& db, const sweep::Sweep& sw, const sweep::Bench& bench) {
  RunInfo info;
  Statement q(db,  // names come from submitted files: bound, never spliced into the SQL
              "SELECT id FROM runs WHERE status IN ('running','paused','aborted') AND sweep_name = ? AND bench_id = ? "
              "ORDER BY id DESC LIMIT 1");
  q.bind(1, sw.name).bind(2, bench.id);
  if (q.step()) info.id = q.integer(0);
  if (info.id == 0)
    return Error{Errc::kInvalidArgument,
                 "no unfinished run of sweep '" + sw.name + "' on bench '" + bench.id + "' to resume"};
  info.resumed = true;
  // The calibration the run started with: a resumed run goes on applying it.
  Statement c(db,
              "SELECT c.record_json, c.id, c.hash FROM runs r JOIN calibrations c ON c.id = r.calibration_id "
              "WHERE r.id = ?");
  c.bind(1, info.id);
  if (c.step()) {
    auto rec = nlohmann::json::parse(c.text(0), nullptr, false);
    if (rec.is_object()) {
      rec["id"] = c.integer(1);
      rec["hash"] = c.text(2);
      info.calibration = std::move(rec);
    }
  }
  Statement(db, "UPDATE runs SET resumed = resumed + 1, status = 'running' WHERE id = ?").bind(1, info.id).run();
  // Rows of a point that was open when rigd died were rolled back with its transaction.
  Statement d(db,
              "SELECT idx, status, IFNULL(outcome, '') FROM points WHERE run_id = ? AND "
              "status IN ('done','failed','skipped','invalid')");
  d.bind(1, info.id);
  while (d.step()) {
    info.done.push_back(static_cast<int>(d.integer(0)));
    const std::string status = d.text(1);
    info.failed += status == "failed";
    info.invalid += status == "invalid";
    info.not_passed += status == "done" && d.text(2) != "pass";
  }
  return info;
}

Result<RunInfo> create_run(Db& db, const sweep::Sweep& sw, const sweep::Bench& bench, const nlohmann::json& prov) {
  const nlohmann::json cfg = {{"origin", bench.origin}, {"id", bench.id}, {"simulated", bench.simulated}};
  Statement(db,
            "INSERT INTO runs(created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, status, "
            "calibration_id) VALUES (?,?,?,?,?,?,'running',?)")
      .bind(1, iso_utc_now())
      .bind(2, sw.name)
      .bind(3, sw.source.dump())
      .bind(4, bench.id)
      .bind(5, cfg.dump())
      .bind(6, prov.dump())
      .bind(7, prov.contains("calibration") && prov["calibration"].is_object()
                   ? SqlValue(prov["calibration"].value("id", int64_t{0}))
                   : SqlValue())
      .run();
  RunInfo info;
  info.id = db.last_insert_id();
  return info;
}

void insert_estimates(Db& db, int64_t pid, const analysis::PointAnalysis& a) {
  Statement e(db,
              "INSERT INTO estimates(point_id, seq, t, v_paper, v_raw, v, coherence, snr_db, height_m, reject, "
              "paper_reject, v_truth, phase_a, phase_b) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
  for (std::size_t i = 0; i < a.estimates.size(); ++i) {
    const auto& x = a.estimates[i];
    e.bind(1, pid)
        .bind(2, static_cast<int64_t>(x.index))
        .bind(3, x.t_s)
        .bind(4, x.v_paper)
        .bind(5, x.v_raw)
        .bind(6, x.v)
        .bind(7, x.coherence)
        .bind(8, x.snr_db)
        .bind(9, x.height_m)
        .bind(10, analysis::to_string(x.reject))
        .bind(11, analysis::to_string(x.paper_reject))
        .bind(12, a.truth_at_estimate[i])
        .bind(13, x.phase_a)
        .bind(14, x.phase_b)
        .run();
  }
  Statement se(db, "INSERT INTO series(point_id, kind, t, v) VALUES (?,?,?,?)");
  for (const auto& [kind, pts] : a.series)
    for (const auto& [t, v] : pts) se.bind(1, pid).bind(2, kind).bind(3, t).bind(4, v).run();
}

// The stored metrics are the headline (analysis::headline): the figures every report shows.
// `graded` false (an invalid point): the figures are kept, the verdicts are not.
void insert_metrics(Db& db, int64_t pid, const analysis::PointAnalysis& a, bool graded) {
  Statement m(db,
              "INSERT INTO metrics(point_id, method, n, rejected, mse, rmse, bias, std, mse_all, shift_s, verdict, "
              "mse_zero_shift) VALUES (?,?,?,?,?,?,?,?,?,?,?,?)");
  for (const auto& [name, r] : a.methods) bind_method_metrics(m.bind(1, pid).bind(2, name), 3, r, graded).run();
  Statement al(db, "INSERT INTO alignment VALUES (?,?,?,?,?,?,?)");
  for (auto [dev, f] :
       {std::pair{"evalkit", &a.kit}, std::pair{"natnet", &a.mocap}, std::pair{"crazyflie", &a.drone}}) {
    al.bind(1, pid)
        .bind(2, dev)
        .bind(3, f->offset_s)
        .bind(4, f->drift * 1e6)
        .bind(5, f->residual_rms_s)
        .bind(6, static_cast<int64_t>(f->n))
        .bind(7, static_cast<int64_t>(f->poor ? 1 : 0))
        .run();
  }
}

int64_t insert_point_row(Db& db, int64_t run, const sweep::PointSpec& p) {
  Statement(db,
            "INSERT OR REPLACE INTO points(run_id, idx, params_json, status, started_at) VALUES (?,?,?,'recording',?)")
      .bind(1, run)
      .bind(2, static_cast<int64_t>(p.index))
      .bind(3, p.to_json().dump())
      .bind(4, iso_utc_now())
      .run();
  return db.last_insert_id();
}

}  // namespace

// The point's zero-velocity offsets and, when one was applied, the calibration (points.calib_json).
nlohmann::json point_calib_json(const analysis::PointAnalysis& a) {
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); };
  nlohmann::json j = {{"phi0_batrig_rad", opt(a.phi0_batrig)},
                      {"phi0_paper_rad", opt(a.phi0_paper)},
                      {"source", a.calibration ? "calibration" : "static_lead"}};
  if (a.calibration) j["applied"] = a.calibration->to_json();
  return j;
}

// Writer-thread state of the open point. The streamed rows reuse prepared statements.
struct RunWriter::Open {
  int64_t point = 0;  ///< 0: no point open
  std::string error;  ///< the first failed row of the open point
  std::unique_ptr<Statement> pulse, mocap, telemetry;

  // Runs one streamed row; the first failure marks the point, and later rows are skipped.
  template <class F>
  void row(F f) {
    if (point == 0 || !error.empty()) return;
    try {
      f();
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  // Opens the point's transaction and inserts its row ('recording'); a failure marks the point,
  // so its rows are skipped and its commit reports it.
  void open(Db& db, int64_t run, const sweep::PointSpec& p) {
    point = -1;  // open, but the row is not in yet
    if (auto s = db.exec("BEGIN"); !s) {
      error = s.error().message;
      return;
    }
    row([&] { point = insert_point_row(db, run, p); });
  }
  void close(Db& db, bool commit) {
    if (point != 0) db.exec(commit ? "COMMIT" : "ROLLBACK");  // (a failed BEGIN: nothing to roll back)
    point = 0;
    error.clear();
  }
};

RunWriter::RunWriter(Writer& w) : w_(w), open_(std::make_shared<Open>()) {}
RunWriter::~RunWriter() = default;

void RunWriter::open_run(const sweep::Sweep& sw, const sweep::Bench& bench, const nlohmann::json& provenance,
                         bool resume, std::function<void(Result<RunInfo>)> done) {
  w_.post([sw, bench, provenance, resume, done](Db& db) {
    Result<RunInfo> r = Error{Errc::kPermanent, "not run"};
    try {
      r = resume ? reopen_run(db, sw, bench) : create_run(db, sw, bench, provenance);
    } catch (const std::exception& e) {
      r = Error{Errc::kPermanent, e.what()};
    }
    done(std::move(r));
  });
}

void RunWriter::record_sensors(int64_t run, const std::map<int, uint32_t>& fop_hz) {
  w_.post([run, fop_hz](Db& db) {
    Statement s(db, "INSERT OR REPLACE INTO run_sensors(run_id, sensor_id, fop_hz) VALUES (?,?,?)");
    for (const auto& [id, f] : fop_hz) s.bind(1, run).bind(2, id).bind(3, static_cast<int64_t>(f)).run();
  });
}

void RunWriter::log_event(int64_t run, const std::string& kind, const std::string& who, const nlohmann::json& detail) {
  w_.post([=](Db& db) {
    Statement(db, "INSERT INTO events(run_id, at, kind, who, detail_json) VALUES (?,?,?,?,?)")
        .bind(1, run)
        .bind(2, iso_utc_now())
        .bind(3, kind)
        .bind(4, who)
        .bind(5, detail.dump())
        .run();
  });
}

void RunWriter::begin_point(int64_t run, const sweep::PointSpec& p) {
  w_.post([o = open_, run, p](Db& db) {
    o->close(db, false);  // a point left open by a lost abort is not kept
    o->open(db, run, p);
  });
}

void RunWriter::pulse(int seq, const devices::KitRecord& r) {
  w_.post([o = open_, seq, r](Db& db) {
    o->row([&] {
      if (!o->pulse) o->pulse = std::make_unique<Statement>(db, "INSERT INTO pulses VALUES (?,?,?,?,?,?,?,?)");
      o->pulse->bind(1, o->point)
          .bind(2, static_cast<int64_t>(seq))
          .bind(3, static_cast<int64_t>(r.record.tx_id))
          .bind(4, static_cast<int64_t>(r.record.rx_id))
          .bind(5, static_cast<int64_t>(r.time_us))
          .bind(6, r.host_time_s)
          .bind(7, static_cast<int64_t>(r.first_sample))
          .bind_blob(8, r.record.iq.data(), r.record.iq.size() * sizeof(protocols::IqSample))
          .run();
    });
  });
}

void RunWriter::mocap(const devices::MocapSample& m) {
  w_.post([o = open_, m](Db& db) {
    o->row([&] {
      if (!o->mocap)
        o->mocap = std::make_unique<Statement>(
            db, "INSERT INTO mocap(point_id, t, host_time, x, y, z, tracked, latency_s) VALUES (?,?,?,?,?,?,?,?)");
      o->mocap->bind(1, o->point)
          .bind(2, m.t_exposure_s)
          .bind(3, m.host_time_s)
          .bind(4, m.pos[0])
          .bind(5, m.pos[1])
          .bind(6, m.pos[2])
          .bind(7, static_cast<int64_t>(m.tracked ? 1 : 0))
          .bind(8, m.latency_s)
          .run();
    });
  });
}

void RunWriter::telemetry(const devices::TelemetrySample& s) {
  w_.post([o = open_, s](Db& db) {
    o->row([&] {
      if (!o->telemetry) o->telemetry = std::make_unique<Statement>(db, "INSERT INTO telemetry VALUES (?,?,?,?,?)");
      for (const auto& [n, v] : s.values)
        o->telemetry->bind(1, o->point).bind(2, s.t_drone_s).bind(3, s.host_time_s).bind(4, n).bind(5, v).run();
    });
  });
}

void RunWriter::commit_point(int64_t run, const sweep::PointSpec& p, const std::string& status,
                             const std::string& reason, std::shared_ptr<const analysis::PointAnalysis> a,
                             Writer::Done done) {
  auto job = [o = open_, run, p, status, reason, a](Db& db) {
    if (o->point == 0) o->open(db, run, p);  // no recording (failed before it started): open it now
    o->row([&] {
      Statement(db,
                "UPDATE points SET status = ?, outcome = ?, reason = ?, finished_at = ?, host_timing_json = ?, "
                "calib_json = ?, recording_json = ? WHERE id = ?")
          .bind(1, status)
          .bind(2, a && status == "done" ? sweep::to_string(a->verdict) : "")  // invalid: not graded
          .bind(3, reason)
          .bind(4, iso_utc_now())
          .bind(5, a ? SqlValue(a->host.to_json().dump()) : SqlValue())
          .bind(6, a ? SqlValue(point_calib_json(*a).dump()) : SqlValue())
          .bind(7, a && !a->recording.is_null() ? SqlValue(a->recording.dump()) : SqlValue())
          .bind(8, o->point)
          .run();
      if (a) {
        insert_estimates(db, o->point, *a);
        insert_metrics(db, o->point, *a, status == "done");
      }
    });
    if (!o->error.empty()) {
      const std::string e = "point " + std::to_string(p.index) + " not stored (rolled back): " + o->error;
      o->close(db, false);
      throw SqlError(e);
    }
    o->close(db, true);
  };
  w_.post(std::move(job), std::move(done));
}

void RunWriter::abort_point() {
  w_.post([o = open_](Db& db) { o->close(db, false); });
}

std::string run_outcome(Db& db, int64_t run, const std::string& status) {
  if (status != "finished") return "fail";  // not every point ran
  Statement q(db,
              "SELECT SUM(status IN ('failed','invalid') OR (status = 'done' AND IFNULL(outcome,'') "
              "NOT IN ('pass','marginal'))), SUM(status = 'done' AND outcome = 'marginal') FROM points "
              "WHERE run_id = ?");
  q.bind(1, run);
  if (!q.step()) return "fail";
  if (q.integer(0) > 0) return "fail";
  return q.integer(1) > 0 ? "marginal" : "pass";
}

void RunWriter::finish_run(int64_t run, const std::string& status) {
  w_.post([=](Db& db) {
    Statement(db, "UPDATE runs SET status = ?, outcome = ?, finished_at = ? WHERE id = ?")
        .bind(1, status)
        .bind(2, run_outcome(db, run, status))
        .bind(3, iso_utc_now())
        .bind(4, run)
        .run();
  });
}

Statement& bind_method_metrics(Statement& m, int col, const analysis::MethodResult& r, bool graded) {
  const analysis::Headline h = analysis::headline(r.score);
  return m.bind(col, static_cast<int64_t>(h.best.n))
      .bind(col + 1, static_cast<int64_t>(h.rejected))
      .bind(col + 2, h.best.mse)
      .bind(col + 3, h.best.rmse)
      .bind(col + 4, h.best.bias)
      .bind(col + 5, h.best.std)
      .bind(col + 6, r.score.all_best.mse)
      .bind(col + 7, h.shift_s)
      .bind(col + 8, graded && r.graded ? sweep::to_string(r.verdict) : "")
      .bind(col + 9, h.mse_zero_shift);
}

nlohmann::json run_summary(Db& db, int64_t run) {
  Statement q(db,
              "SELECT m.method, json_extract(p.params_json, '$.surface'), AVG(m.mse), COUNT(*) FROM metrics m "
              "JOIN points p ON p.id = m.point_id WHERE p.run_id = ? AND p.status = 'done' AND m.mse IS NOT NULL "
              "GROUP BY 1, 2 ORDER BY 1, 2");
  q.bind(1, run);
  nlohmann::json out = nlohmann::json::object();
  while (q.step()) out[q.text(0)][q.is_null(1) ? "?" : q.text(1)] = {{"mse", q.num(2)}, {"points", q.integer(3)}};
  return out;
}

}  // namespace rig::storage
