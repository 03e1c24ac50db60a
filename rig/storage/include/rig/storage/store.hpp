#pragma once
// Results storage: one SQLite file in WAL mode, written by one thread, read by any number of
// connections without blocking the writer. The schema is versioned (PRAGMA user_version) and
// migrated forward on open. Writes are jobs queued to the writer thread; a sweep point's rows go
// into one transaction (begin_point … commit_point), so a crash mid-point leaves no trace of it
// and everything committed before is intact. Memory stays bounded: rows stream to SQLite as they
// come; nothing holds a run in RAM.
// Threading: post() from any thread; jobs run in order on the writer thread.
// Errors: a job reports failure by throwing (SqlError from storage::Statement, or any
// std::exception); the writer catches it, records it (last_error, failed_jobs) and hands it to the
// job's completion, if it has one, as a Status (kPermanent). Nothing throws across threads.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "rig/core/result.hpp"

struct sqlite3;

namespace rig::storage {

inline constexpr int kSchemaVersion = 8;

/// A connection for reading (or for the writer thread's own use). Not thread-safe: one per thread.
class Db {
 public:
  static Result<std::unique_ptr<Db>> open(const std::string& path, bool read_only);
  ~Db();
  sqlite3* handle() { return db_; }
  /// Runs one or more statements without parameters (DDL, BEGIN/COMMIT). For anything with
  /// values use storage::Statement.
  Status exec(const std::string& sql);
  int64_t last_insert_id() const;

 private:
  explicit Db(sqlite3* db) : db_(db) {}
  sqlite3* db_ = nullptr;
};

/// Creates or migrates the schema to kSchemaVersion.
Status migrate(Db& db);

class Writer {
 public:
  using Job = std::function<void(Db&)>;
  /// Runs on the writer thread after its job, with the job's outcome.
  using Done = std::function<void(Status)>;
  /// Opens (creating and migrating) the database and starts the writer thread.
  static Result<std::unique_ptr<Writer>> open(const std::string& path);
  ~Writer();  ///< drains the queue, then stops

  void post(Job job, Done done = nullptr);
  /// Blocks until every job posted before this call has run (tests, shutdown).
  void flush();
  std::size_t queue_depth() const;
  std::size_t max_queue_depth() const;
  std::string last_error() const;
  uint64_t failed_jobs() const;

 private:
  Writer() = default;
  void run();
  std::unique_ptr<Db> db_;
  mutable std::mutex m_;
  std::condition_variable cv_, drained_;
  std::deque<std::pair<Job, Done>> q_;
  std::size_t max_depth_ = 0, running_ = 0;
  bool stop_ = false;
  std::string last_error_;
  uint64_t failed_jobs_ = 0;
  std::thread thread_;
};

}  // namespace rig::storage
