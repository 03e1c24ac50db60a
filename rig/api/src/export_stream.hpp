#pragma once
// Run exports as chunked HTTP bodies of any size with bounded memory. Each export runs on its own
// thread with its own read-only connection inside one read transaction (a consistent snapshot,
// and no reader-pool thread held by a slow client); it hands chunks to the I/O thread and waits
// while kInFlight of them are not yet written, so rigd holds at most kInFlight × 64 KiB per
// export, whatever the run's size. At most kMaxRunning at once (the caller answers 503 beyond).
// A client that goes away cancels its export at the next chunk; one that stops reading is cut
// off after 3 × the request timeout without progress. Trade-off: the read transaction holds its
// WAL snapshot while the client reads, so a client that trickles (a chunk every few seconds)
// keeps SQLite from checkpointing past it and the WAL grows until the export ends.
//
// Threading: start() and running() on the I/O thread; the destructor (after the io_context has
// stopped) cancels every export and joins its thread. Errors: an unknown run or format is an
// ordinary error reply (nothing sent yet); a database error midway aborts the body (the client
// sees it cut short); every export's end is logged ("export K (run N as F) done|cancelled|…").

#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio/io_context.hpp>

#include "rig/http/router.hpp"

namespace rig::api {

class ExportStreams {
 public:
  static constexpr int kMaxRunning = 2;
  static constexpr std::size_t kInFlight = 2;

  ExportStreams(boost::asio::io_context& io, std::string db_path) : io_(io), db_path_(std::move(db_path)) {}
  ~ExportStreams();
  /// false when kMaxRunning exports are running already.
  bool start(std::shared_ptr<http::Exchange> ex, int64_t run, std::string format);
  std::size_t running() const;

 private:
  struct Job;
  /// The export on its thread; returns what became of it, for the log.
  std::string produce(const std::shared_ptr<Job>& job) const;
  void reap();
  boost::asio::io_context& io_;
  std::string db_path_;
  std::vector<std::pair<std::shared_ptr<Job>, std::thread>> jobs_;
  uint64_t started_ = 0;
};

}  // namespace rig::api
