#pragma once
// Reader threads for queries (the REST API's run listings, time series, exports), each with its
// own read-only connection: WAL lets them read while the writer thread writes, and neither waits
// for the other. A job runs on a reader thread and hands its result back itself (the API posts it
// to the I/O thread). The queue is bounded so a burst of slow queries cannot pile up memory.
// Threading: post() from any thread. Errors: post() returns false when the queue is full.

#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rig/storage/store.hpp"

namespace rig::storage {

class ReaderPool {
 public:
  using Job = std::function<void(Db&)>;
  /// Opens `threads` read-only connections to `path` (which must exist and be migrated).
  static Result<std::unique_ptr<ReaderPool>> open(const std::string& path, int threads, std::size_t max_queue = 256);
  ~ReaderPool();
  bool post(Job job);
  std::size_t queue_depth() const;
  /// The database file (for a job that needs its own connection, e.g. a long export).
  const std::string& path() const { return path_; }

 private:
  ReaderPool() = default;
  void run(Db& db);
  std::vector<std::unique_ptr<Db>> dbs_;
  std::vector<std::thread> threads_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::deque<Job> q_;
  std::size_t max_queue_ = 256;
  std::string path_;
  bool stop_ = false;
};

}  // namespace rig::storage
