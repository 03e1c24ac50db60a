#pragma once
// Calibration inside rigd: when a calibration sweep's run finishes, its record is derived from the
// stored rows (on a reader thread), stored and made the bench's active calibration (through the
// writer), and rigd is told (on_active) so later runs apply it; a technician can activate another
// record (roll back). Each change is an event "calibration" ({"event": "created"|"activated"|
// "failed", "id", "run", "hash", "who", "error"}).
// Threading: I/O thread only; `on_active`, `emit` and the commands' `done` run there.
// Errors: as values to `done` (kNotFound: no such record, kRejected: another bench's, kPermanent:
// the database); a calibration run whose record cannot be derived emits "failed" with the reason.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <boost/asio/io_context.hpp>
#include <nlohmann/json.hpp>

#include "rig/core/result.hpp"
#include "rig/storage/reader_pool.hpp"
#include "rig/storage/store.hpp"

namespace rig::calibration {

class CalibrationService {
 public:
  using Emit = std::function<void(const nlohmann::json& data, const std::string& who)>;
  CalibrationService(boost::asio::io_context& io, storage::Writer& writer, storage::ReaderPool& readers,
                     std::string bench, std::function<void(const nlohmann::json& active)> on_active, Emit emit);
  ~CalibrationService();

  /// At start-up, on the caller's connection: the bench's active record, if any (then on_active).
  void load(storage::Db& db);
  /// Every run's end: derives a record when it was a calibration sweep that finished; `then`
  /// (optional) runs on the I/O thread once that is done or known not to apply.
  void run_ended(int64_t run, std::function<void()> then = nullptr);
  void activate(int64_t id, const std::string& who, const std::string& why,
                std::function<void(Result<nlohmann::json>)> done);
  const std::optional<nlohmann::json>& active() const { return active_; }
  const std::string& bench() const { return bench_; }

 private:
  void store(nlohmann::json record, int64_t run, std::function<void()> then);
  void became_active(const nlohmann::json& record);

  boost::asio::io_context& io_;
  storage::Writer& writer_;
  storage::ReaderPool& readers_;
  std::string bench_;
  std::function<void(const nlohmann::json&)> on_active_;
  Emit emit_;
  std::optional<nlohmann::json> active_;
  std::shared_ptr<int> alive_ = std::make_shared<int>(0);  ///< completions run only while this lives
};

}  // namespace rig::calibration
