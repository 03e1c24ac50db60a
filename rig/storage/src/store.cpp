#include <sqlite3.h>

#include "rig/storage/store.hpp"

#include <tuple>

namespace rig::storage {

Result<std::unique_ptr<Db>> Db::open(const std::string& path, bool read_only) {
  sqlite3* h = nullptr;
  const int flags = read_only ? SQLITE_OPEN_READONLY : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  if (sqlite3_open_v2(path.c_str(), &h, flags | SQLITE_OPEN_NOMUTEX, nullptr) != SQLITE_OK) {
    std::string msg = h ? sqlite3_errmsg(h) : "out of memory";
    sqlite3_close(h);
    return Error{Errc::kPermanent, "cannot open database " + path + ": " + msg};
  }
  sqlite3_busy_timeout(h, 5000);
  auto db = std::unique_ptr<Db>(new Db(h));
  if (!read_only) {
    if (auto s = db->exec("PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON;"); !s)
      return s.error();
  }
  return db;
}

Db::~Db() {
  sqlite3_close_v2(db_);
}  // v2: cached statements may still be open

Status Db::exec(const std::string& sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    std::string m = err ? err : "unknown error";
    sqlite3_free(err);
    return Error{Errc::kPermanent, "sqlite: " + m};
  }
  return ok_status();
}

int64_t Db::last_insert_id() const {
  return sqlite3_last_insert_rowid(db_);
}

Result<std::unique_ptr<Writer>> Writer::open(const std::string& path) {
  auto db = Db::open(path, false);
  if (!db) return db.error();
  if (auto s = migrate(**db); !s) return s.error();
  auto w = std::unique_ptr<Writer>(new Writer());
  w->db_ = std::move(db.value());
  w->thread_ = std::thread([p = w.get()] { p->run(); });
  return w;
}

Writer::~Writer() {
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Writer::post(Job job, Done done) {
  {
    std::lock_guard<std::mutex> l(m_);
    q_.emplace_back(std::move(job), std::move(done));
    max_depth_ = std::max(max_depth_, q_.size());
  }
  cv_.notify_one();
}

void Writer::flush() {
  std::unique_lock<std::mutex> l(m_);
  drained_.wait(l, [this] { return q_.empty() && running_ == 0; });
}

std::size_t Writer::queue_depth() const {
  std::lock_guard<std::mutex> l(m_);
  return q_.size();
}
std::size_t Writer::max_queue_depth() const {
  std::lock_guard<std::mutex> l(m_);
  return max_depth_;
}
std::string Writer::last_error() const {
  std::lock_guard<std::mutex> l(m_);
  return last_error_;
}
uint64_t Writer::failed_jobs() const {
  std::lock_guard<std::mutex> l(m_);
  return failed_jobs_;
}

void Writer::run() {
  while (true) {
    Job job;
    Done done;
    {
      std::unique_lock<std::mutex> l(m_);
      cv_.wait(l, [this] { return stop_ || !q_.empty(); });
      if (q_.empty()) return;  // stop requested and drained
      std::tie(job, done) = std::move(q_.front());
      q_.pop_front();
      ++running_;
    }
    Status outcome = ok_status();
    try {
      job(*db_);
    } catch (const std::exception& e) {
      outcome = Error{Errc::kPermanent, e.what()};
      std::lock_guard<std::mutex> l(m_);
      last_error_ = e.what();
      ++failed_jobs_;
    }
    if (done) done(outcome);
    {
      std::lock_guard<std::mutex> l(m_);
      --running_;
    }
    drained_.notify_all();
  }
}

}  // namespace rig::storage
