#pragma once
// Rescoring inside rigd: the run is rebuilt and analysed on a reader thread (rescore_run), the new
// version stored through the writer, and an event "analysis" ({"event": "rescored", "run",
// "version", "calibration_id", "who"}) emitted once it is committed.
// Threading: I/O thread only; `done` and `emit` run there.
// Errors: as values to `done`: kNotFound (no such run or calibration), kRejected (the run cannot be
// rescored, or the calibration is another bench's; the message says which point and why), kBusy
// (the reader queue is full), kPermanent (the database).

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

namespace rig::rescore {

class RescoreService {
 public:
  using Emit = std::function<void(const nlohmann::json& data, const std::string& who)>;
  RescoreService(boost::asio::io_context& io, storage::Writer& writer, storage::ReaderPool& readers, Emit emit);
  ~RescoreService();

  /// `calibration` nullopt: uncalibrated (each point's static lead). `done` gets the stored version
  /// (store_rescore's summary).
  void rescore(int64_t run, std::optional<int64_t> calibration, const std::string& who,
               std::function<void(Result<nlohmann::json>)> done);

 private:
  boost::asio::io_context& io_;
  storage::Writer& writer_;
  storage::ReaderPool& readers_;
  Emit emit_;
  std::optional<int64_t> running_;                         ///< the run being rescored
  std::shared_ptr<int> alive_ = std::make_shared<int>(0);  ///< completions run only while this lives
};

}  // namespace rig::rescore
