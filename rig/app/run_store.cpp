#include "run_store.hpp"

#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <ctime>

#include "rig/version.hpp"

namespace rig::app {
namespace {

// The point being recorded: its row is inserted (status 'recording') when the transaction opens,
// and the streamed rows reference it. Writer-thread state: jobs run in order on that thread.
thread_local int64_t g_point = 0;

std::string now_iso() {
  const std::time_t t = std::time(nullptr);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

struct Stmt {
  Stmt(sqlite3* db, const char* sql) { sqlite3_prepare_v2(db, sql, -1, &s, nullptr); }
  ~Stmt() { sqlite3_finalize(s); }
  Stmt& bind(int i, double v) {
    std::isfinite(v) ? sqlite3_bind_double(s, i, v) : sqlite3_bind_null(s, i);
    return *this;
  }
  Stmt& bind(int i, int64_t v) {
    sqlite3_bind_int64(s, i, v);
    return *this;
  }
  Stmt& bind(int i, const std::string& v) {
    sqlite3_bind_text(s, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& blob(int i, const void* p, int n) {
    sqlite3_bind_blob(s, i, p, n, SQLITE_TRANSIENT);
    return *this;
  }
  void run() {
    if (sqlite3_step(s) != SQLITE_DONE)
      throw std::runtime_error(std::string("sqlite: ") + sqlite3_errmsg(sqlite3_db_handle(s)));
    sqlite3_reset(s);
  }
  sqlite3_stmt* s = nullptr;
};

}  // namespace

Result<RunInfo> open_run(storage::Db& db, const sweep::Sweep& sw, const sweep::Bench& bench, const nlohmann::json& prov,
                         bool resume) {
  RunInfo info;
  if (resume) {
    {  // names come from submitted files: bound, never spliced into the SQL
      Stmt q(db.handle(),
             "SELECT id FROM runs WHERE status IN ('running','paused','aborted') AND sweep_name = ? AND bench_id = ? "
             "ORDER BY id DESC LIMIT 1");
      q.bind(1, sw.name).bind(2, bench.id);
      if (sqlite3_step(q.s) == SQLITE_ROW) info.id = sqlite3_column_int64(q.s, 0);
    }
    if (info.id == 0)
      return Error{Errc::kInvalidArgument,
                   "no unfinished run of sweep '" + sw.name + "' on bench '" + bench.id + "' to resume"};
    info.resumed = true;
    db.exec("UPDATE runs SET resumed = resumed + 1, status = 'running' WHERE id = " + std::to_string(info.id));
    db.query("SELECT idx FROM points WHERE run_id = " + std::to_string(info.id) +
                 " AND status IN ('done','failed','skipped')",
             [&](const auto& r) { info.done.push_back(std::stoi(*r[0])); });
    // Rows of a point that was open when rigd died were rolled back with its transaction.
    return info;
  }
  Stmt st(db.handle(),
          "INSERT INTO runs(created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, status) "
          "VALUES (?,?,?,?,?,?,'running')");
  nlohmann::json cfg = {{"origin", bench.origin}, {"id", bench.id}, {"simulated", bench.simulated}};
  try {
    st.bind(1, now_iso())
        .bind(2, sw.name)
        .bind(3, sw.source.dump())
        .bind(4, bench.id)
        .bind(5, cfg.dump())
        .bind(6, prov.dump())
        .run();
  } catch (const std::exception& e) {
    return Error{Errc::kPermanent, e.what()};
  }
  info.id = db.last_insert_id();
  return info;
}

void log_event(storage::Writer& w, int64_t run, const std::string& kind, const std::string& who,
               const nlohmann::json& detail) {
  w.post([=](storage::Db& db) {
    Stmt(db.handle(), "INSERT INTO events(run_id, at, kind, who, detail_json) VALUES (?,?,?,?,?)")
        .bind(1, run)
        .bind(2, now_iso())
        .bind(3, kind)
        .bind(4, who)
        .bind(5, detail.dump())
        .run();
  });
}

void begin_point(storage::Writer& w, int64_t run, const sweep::PointSpec& p) {
  w.post([run, p](storage::Db& db) {
    db.exec("BEGIN");
    Stmt(db.handle(),
         "INSERT OR REPLACE INTO points(run_id, idx, params_json, status, started_at) VALUES (?,?,?,'recording',?)")
        .bind(1, run)
        .bind(2, static_cast<int64_t>(p.index))
        .bind(3, p.to_json().dump())
        .bind(4, now_iso())
        .run();
    g_point = db.last_insert_id();
  });
}

void store_pulse(storage::Writer& w, int seq, const devices::KitRecord& r) {
  w.post([seq, r](storage::Db& db) {
    static thread_local std::unique_ptr<Stmt> st;
    if (!st) st = std::make_unique<Stmt>(db.handle(), "INSERT INTO pulses VALUES (?,?,?,?,?,?,?,?)");
    st->bind(1, g_point)
        .bind(2, static_cast<int64_t>(seq))
        .bind(3, static_cast<int64_t>(r.record.tx_id))
        .bind(4, static_cast<int64_t>(r.record.rx_id))
        .bind(5, static_cast<int64_t>(r.time_us))
        .bind(6, r.host_time_s)
        .bind(7, static_cast<int64_t>(r.first_sample))
        .blob(8, r.record.iq.data(), static_cast<int>(r.record.iq.size() * sizeof(protocols::IqSample)));
    st->run();
  });
}

void store_mocap(storage::Writer& w, const devices::MocapSample& m) {
  w.post([m](storage::Db& db) {
    static thread_local std::unique_ptr<Stmt> st;
    if (!st) st = std::make_unique<Stmt>(db.handle(), "INSERT INTO mocap VALUES (?,?,?,?,?,?,?)");
    st->bind(1, g_point)
        .bind(2, m.t_exposure_s)
        .bind(3, m.host_time_s)
        .bind(4, m.pos[0])
        .bind(5, m.pos[1])
        .bind(6, m.pos[2])
        .bind(7, static_cast<int64_t>(m.tracked ? 1 : 0));
    st->run();
  });
}

void store_telemetry(storage::Writer& w, const devices::TelemetrySample& s) {
  w.post([s](storage::Db& db) {
    static thread_local std::unique_ptr<Stmt> st;
    if (!st) st = std::make_unique<Stmt>(db.handle(), "INSERT INTO telemetry VALUES (?,?,?,?,?)");
    for (const auto& [n, v] : s.values) {
      st->bind(1, g_point).bind(2, s.t_drone_s).bind(3, s.host_time_s).bind(4, n).bind(5, v);
      st->run();
    }
  });
}

void commit_point(storage::Writer& w, int64_t run, const sweep::PointSpec& p, const std::string& status,
                  const std::string& reason, const PointAnalysis* a) {
  std::shared_ptr<PointAnalysis> copy = a ? std::make_shared<PointAnalysis>(*a) : nullptr;
  w.post([=](storage::Db& db) {
    if (g_point == 0) {  // no recording (the point failed before it started): open it now
      db.exec("BEGIN");
      Stmt(db.handle(), "INSERT OR REPLACE INTO points(run_id, idx, params_json, status) VALUES (?,?,?,'recording')")
          .bind(1, run)
          .bind(2, static_cast<int64_t>(p.index))
          .bind(3, p.to_json().dump())
          .run();
      g_point = db.last_insert_id();
    }
    const int64_t pid = g_point;
    g_point = 0;
    Stmt(db.handle(), "UPDATE points SET status = ?, outcome = ?, reason = ?, finished_at = ? WHERE id = ?")
        .bind(1, status)
        .bind(2, copy ? std::string(sweep::to_string(copy->verdict)) : std::string(""))
        .bind(3, reason)
        .bind(4, now_iso())
        .bind(5, pid)
        .run();
    if (copy) {
      Stmt e(db.handle(),
             "INSERT INTO estimates(point_id, seq, t, v_paper, v_raw, v, coherence, snr_db, height_m, reject, "
             "paper_reject, v_truth, phase_a, phase_b) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
      for (std::size_t i = 0; i < copy->estimates.size(); ++i) {
        const auto& x = copy->estimates[i];
        e.bind(1, pid)
            .bind(2, static_cast<int64_t>(x.index))
            .bind(3, x.t_s)
            .bind(4, x.v_paper)
            .bind(5, x.v_raw)
            .bind(6, x.v)
            .bind(7, x.coherence)
            .bind(8, x.snr_db)
            .bind(9, x.height_m)
            .bind(10, std::string(analysis::to_string(x.reject)))
            .bind(11, std::string(analysis::to_string(x.paper_reject)))
            .bind(12, copy->truth_at_estimate[i])
            .bind(13, x.phase_a)
            .bind(14, x.phase_b);
        e.run();
      }
      Stmt se(db.handle(), "INSERT INTO series(point_id, kind, t, v) VALUES (?,?,?,?)");
      for (const auto& [kind, pts] : copy->series) {
        for (const auto& [t, v] : pts) {
          se.bind(1, pid).bind(2, kind).bind(3, t).bind(4, v);
          se.run();
        }
      }
      Stmt m(db.handle(), "INSERT INTO metrics VALUES (?,?,?,?,?,?,?,?,?,?,?)");
      for (const auto& [name, r] : copy->methods) {
        const bool all = name == "batrig";
        const auto& met = all ? r.score.all_best : r.score.accepted_best;
        m.bind(1, pid)
            .bind(2, name)
            .bind(3, static_cast<int64_t>(met.n))
            .bind(4, static_cast<int64_t>(r.score.rejected))
            .bind(5, met.mse)
            .bind(6, met.rmse)
            .bind(7, met.bias)
            .bind(8, met.std)
            .bind(9, r.score.all_best.mse)
            .bind(10, r.score.best_shift_s)
            .bind(11, r.graded ? std::string(sweep::to_string(r.verdict)) : std::string(""));
        m.run();
      }
      Stmt al(db.handle(), "INSERT INTO alignment VALUES (?,?,?,?,?,?,?)");
      for (auto [dev, f] : {std::pair{"evalkit", &copy->kit}, std::pair{"natnet", &copy->mocap},
                            std::pair{"crazyflie", &copy->drone}}) {
        al.bind(1, pid)
            .bind(2, std::string(dev))
            .bind(3, f->offset_s)
            .bind(4, f->drift * 1e6)
            .bind(5, f->residual_rms_s)
            .bind(6, static_cast<int64_t>(f->n))
            .bind(7, static_cast<int64_t>(f->poor ? 1 : 0));
        al.run();
      }
    }
    db.exec("COMMIT");
  });
}

void abort_point(storage::Writer& w) {
  w.post([](storage::Db& db) {
    if (g_point != 0) db.exec("ROLLBACK");
    g_point = 0;
  });
}

void finish_run(storage::Writer& w, int64_t run, const std::string& status, const std::string& outcome) {
  w.post([=](storage::Db& db) {
    Stmt(db.handle(), "UPDATE runs SET status = ?, outcome = ?, finished_at = ? WHERE id = ?")
        .bind(1, status)
        .bind(2, outcome)
        .bind(3, now_iso())
        .bind(4, run)
        .run();
  });
}

}  // namespace rig::app
