#include "rig/rescore/service.hpp"

#include <stdexcept>

#include <boost/asio/post.hpp>

#include "rig/calibration/store.hpp"
#include "rig/log/log.hpp"
#include "rig/rescore/rescore.hpp"

namespace rig::rescore {

namespace asio = boost::asio;
using nlohmann::json;

RescoreService::RescoreService(asio::io_context& io, storage::Writer& writer, storage::ReaderPool& readers, Emit emit)
    : io_(io), writer_(writer), readers_(readers), emit_(std::move(emit)) {}

RescoreService::~RescoreService() = default;

void RescoreService::rescore(int64_t run, std::optional<int64_t> calibration, const std::string& who,
                             std::function<void(Result<json>)> user_done) {
  if (running_)
    return user_done(
        Error{Errc::kRejected, "run " + std::to_string(*running_) + " is being rescored: try again after"});
  running_ = run;
  auto done = [this, user_done, alive = std::weak_ptr<int>(alive_)](Result<json> r) {
    if (!alive.expired()) running_.reset();
    user_done(std::move(r));
  };
  // The reader and writer threads reach the I/O thread through `io` (which outlives this service),
  // never through `this`.
  auto fail = [&io = io_, done](Errc code, std::string why) {
    asio::post(io, [done, code, why = std::move(why)] { done(Error{code, why}); });
  };
  auto stored = [this, &io = io_, done, who, alive = std::weak_ptr<int>(alive_)](std::shared_ptr<json> out, Status st) {
    asio::post(io, [this, done, who, out, st, alive] {
      if (alive.expired()) return;
      if (!st) return done(Error{Errc::kPermanent, "storing the analysis: " + st.error().what()});
      log::get("rigd")->info("run {} rescored as analysis version {} (calibration {}) by {}", (*out)["run"].dump(),
                             (*out)["version"].dump(), (*out)["calibration_id"].dump(), who);
      emit_({{"event", "rescored"},
             {"run", (*out)["run"]},
             {"version", (*out)["version"]},
             {"calibration_id", (*out)["calibration_id"]}},
            who);
      done(*out);
    });
  };
  const bool queued = readers_.post([&writer = writer_, run, calibration, who, fail, stored](storage::Db& db) {
    auto r = std::make_shared<Rescore>();
    try {
      std::optional<json> record;
      if (calibration) record = calibration::get_record(db, *calibration);
      *r = rescore_run(db, run, record ? &*record : nullptr);
    } catch (const std::out_of_range& e) {
      return fail(Errc::kNotFound, e.what());
    } catch (const std::invalid_argument& e) {
      return fail(Errc::kRejected, e.what());
    } catch (const std::exception& e) {
      return fail(Errc::kPermanent, e.what());
    }
    auto out = std::make_shared<json>();
    writer.post([r, out, who](storage::Db& w) { *out = store_rescore(w, *r, who); },
                [out, stored](Status st) { stored(out, st); });
  });
  if (!queued) fail(Errc::kTransient, "the query queue is full: try again");
}

}  // namespace rig::rescore
