#include "rig/storage/reader_pool.hpp"

#include <sqlite3.h>

namespace rig::storage {

Result<std::unique_ptr<ReaderPool>> ReaderPool::open(const std::string& path, int threads, std::size_t max_queue) {
  std::unique_ptr<ReaderPool> p(new ReaderPool());
  p->max_queue_ = max_queue;
  p->path_ = path;
  for (int i = 0; i < threads; ++i) {
    auto db = Db::open(path, true);
    if (!db) return db.error();
    sqlite3_busy_timeout((*db)->handle(), 2000);
    p->dbs_.push_back(std::move(db.value()));
  }
  for (auto& db : p->dbs_) p->threads_.emplace_back([pp = p.get(), d = db.get()] { pp->run(*d); });
  return p;
}

ReaderPool::~ReaderPool() {
  {
    std::lock_guard l(m_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
}

bool ReaderPool::post(Job job) {
  {
    std::lock_guard l(m_);
    if (q_.size() >= max_queue_) return false;
    q_.push_back(std::move(job));
  }
  cv_.notify_one();
  return true;
}

std::size_t ReaderPool::queue_depth() const {
  std::lock_guard l(m_);
  return q_.size();
}

void ReaderPool::run(Db& db) {
  for (;;) {
    Job j;
    {
      std::unique_lock l(m_);
      cv_.wait(l, [&] { return stop_ || !q_.empty(); });
      if (q_.empty()) return;
      j = std::move(q_.front());
      q_.pop_front();
    }
    j(db);  // jobs catch their own errors (they report them as HTTP 500)
  }
}

}  // namespace rig::storage
