#include "rig/calibration/service.hpp"

#include <boost/asio/post.hpp>

#include "rig/calibration/record.hpp"
#include "rig/calibration/store.hpp"
#include "rig/log/log.hpp"
#include "rig/storage/statement.hpp"

namespace rig::calibration {

namespace asio = boost::asio;
using nlohmann::json;

CalibrationService::CalibrationService(asio::io_context& io, storage::Writer& writer, storage::ReaderPool& readers,
                                       std::string bench, std::function<void(const json&)> on_active, Emit emit)
    : io_(io),
      writer_(writer),
      readers_(readers),
      bench_(std::move(bench)),
      on_active_(std::move(on_active)),
      emit_(std::move(emit)) {}

CalibrationService::~CalibrationService() = default;

void CalibrationService::load(storage::Db& db) {
  if (auto r = active_record(db, bench_)) became_active(*r);
}

void CalibrationService::became_active(const json& record) {
  active_ = record;
  log::get("calibration")
      ->info("calibration {} active on bench {} (hash {})", record.value("id", 0), bench_,
             record.value("hash", "").substr(0, 12));
  if (on_active_) on_active_(record);
}

void CalibrationService::run_ended(int64_t run, std::function<void()> then) {
  // Reader and writer completions capture the io_context, not this service (which may be gone).
  const bool queued = readers_.post([this, &io = io_, run, then, alive = std::weak_ptr<int>(alive_)](storage::Db& db) {
    std::optional<json> record;
    std::string error;
    bool applies = true;
    try {
      storage::Statement q(db, "SELECT json_extract(sweep_json, '$.kind') FROM runs WHERE id = ?");
      q.bind(1, run);
      applies = q.step() && !q.is_null(0) && q.text(0) == "calibration";
      if (applies) record = derive_record(db, run);
    } catch (const std::exception& e) {
      error = e.what();
    }
    asio::post(io, [this, run, record, error, applies, then, alive] {
      if (alive.expired()) return;
      if (record) return store(*record, run, then);
      if (applies) {
        log::get("calibration")->error("run {}: no calibration record: {}", run, error);
        emit_({{"event", "failed"}, {"run", run}, {"error", error}}, "rigd");
      }
      if (then) then();
    });
  });
  if (!queued && then) asio::post(io_, then);
}

void CalibrationService::store(json record, int64_t run, std::function<void()> then) {
  auto out = std::make_shared<json>();
  writer_.post(
      [out, record = std::move(record), bench = bench_, run](storage::Db& db) {
        db.exec("BEGIN");
        try {
          *out = insert_record(db, record);
          calibration::activate(db, bench, (*out)["id"].get<int64_t>(), "run " + std::to_string(run),
                                "derived from its run");
          db.exec("COMMIT");
        } catch (...) {
          db.exec("ROLLBACK");
          throw;
        }
      },
      [this, &io = io_, out, run, then, alive = std::weak_ptr<int>(alive_)](Status st) {
        asio::post(io, [this, out, run, st, then, alive] {
          if (alive.expired()) return;
          if (!st) {
            emit_({{"event", "failed"}, {"run", run}, {"error", st.error().message}}, "rigd");
          } else {
            became_active(*out);
            emit_({{"event", "created"}, {"id", (*out)["id"]}, {"run", run}, {"hash", (*out)["hash"]}}, "rigd");
          }
          if (then) then();
        });
      });
}

void CalibrationService::activate(int64_t id, const std::string& who, const std::string& why,
                                  std::function<void(Result<json>)> done) {
  auto out = std::make_shared<std::variant<json, Error>>();
  writer_.post(
      [out, id, who, why, bench = bench_](storage::Db& db) {
        try {
          calibration::activate(db, bench, id, who, why);
          *out = get_record(db, id);
        } catch (const std::out_of_range& e) {
          const bool other = std::string(e.what()).find("belongs to") != std::string::npos;
          *out = Error{other ? Errc::kRejected : Errc::kNotFound, e.what()};
        }
      },
      [this, &io = io_, out, who, done, alive = std::weak_ptr<int>(alive_)](Status st) {
        asio::post(io, [this, out, who, st, done, alive] {
          if (alive.expired()) return;
          if (!st) return done(st.error());
          if (auto* e = std::get_if<Error>(out.get())) return done(*e);
          const json& r = std::get<json>(*out);
          became_active(r);
          emit_({{"event", "activated"}, {"id", r["id"]}, {"hash", r["hash"]}, {"who", who}}, who);
          done(r);
        });
      });
}

}  // namespace rig::calibration
