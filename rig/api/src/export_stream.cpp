#include "export_stream.hpp"

#include <sqlite3.h>

#include <atomic>
#include <condition_variable>
#include <mutex>

#include <boost/asio/post.hpp>

#include "query_params.hpp"
#include "rig/api/queries.hpp"
#include "rig/log/log.hpp"

namespace rig::api {

struct ExportStreams::Job {
  uint64_t id = 0;  // the n-th export since start-up, for the log
  int64_t run = 0;
  std::string format;
  std::shared_ptr<http::Exchange> ex;       // I/O thread only
  std::shared_ptr<http::ChunkedBody> body;  // I/O thread only
  std::mutex m;
  std::condition_variable cv;
  std::size_t in_flight = 0;  // chunks handed over, not yet written (m)
  bool cancelled = false;     // the client went away or rigd stops (m)
  std::atomic<bool> done{false};
  void cancel() {
    {
      std::lock_guard l(m);
      cancelled = true;
    }
    cv.notify_all();
  }
};

namespace {

// Blocks the export thread while kInFlight chunks are on their way; throws once cancelled.
template <class J>
class BodySink final : public ExportSink {
 public:
  BodySink(boost::asio::io_context& io, std::shared_ptr<J> job) : io_(io), job_(std::move(job)) {}

 protected:
  void emit(std::string chunk) override {
    {
      std::unique_lock l(job_->m);
      job_->cv.wait(l, [&] { return job_->cancelled || job_->in_flight < ExportStreams::kInFlight; });
      if (job_->cancelled) throw ExportCancelled("the client went away");
      ++job_->in_flight;
    }
    boost::asio::post(io_, [job = job_, c = std::move(chunk)]() mutable {
      if (!job->body || job->body->closed()) return;
      job->body->write(std::move(c), [job] {
        {
          std::lock_guard l(job->m);
          --job->in_flight;
        }
        job->cv.notify_all();
      });
    });
  }

 private:
  boost::asio::io_context& io_;
  std::shared_ptr<J> job_;
};

}  // namespace

ExportStreams::~ExportStreams() {
  for (auto& [job, thread] : jobs_) job->cancel();
  for (auto& [job, thread] : jobs_) {
    thread.join();
    // Handlers still queued on the stopped io_context hold the job: let go of the exchange and
    // body now, while the server's objects live, not when the io_context is torn down.
    job->ex.reset();
    job->body.reset();
  }
}

void ExportStreams::reap() {
  for (auto it = jobs_.begin(); it != jobs_.end();) {
    if (!it->first->done) {
      ++it;
      continue;
    }
    it->second.join();
    it = jobs_.erase(it);
  }
}

std::size_t ExportStreams::running() const {
  std::size_t n = 0;
  for (const auto& [job, thread] : jobs_) n += job->done ? 0 : 1;
  return n;
}

bool ExportStreams::start(std::shared_ptr<http::Exchange> ex, int64_t run, std::string format) {
  reap();
  if (running() >= static_cast<std::size_t>(kMaxRunning)) return false;
  auto job = std::make_shared<Job>();
  job->id = ++started_;
  job->run = run;
  job->format = std::move(format);
  job->ex = std::move(ex);
  jobs_.emplace_back(job, std::thread([this, job] {
                       const std::string outcome = produce(job);
                       job->done = true;  // the slot is free from here: say so only now
                       log::get("rigd")->info("export {} (run {} as {}) {}", job->id, job->run, job->format, outcome);
                     }));
  return true;
}

std::string ExportStreams::produce(const std::shared_ptr<Job>& job) const {
  auto reply = [this, job](http::Response r) {
    const std::string what = "refused: " + std::to_string(r.status);
    boost::asio::post(io_, [job, r = std::move(r)]() mutable { std::exchange(job->ex, nullptr)->reply(std::move(r)); });
    return what;
  };
  auto db = storage::Db::open(db_path_, true);
  if (!db) return reply(http::Response::error(500, "export: " + db.error().message));
  sqlite3_busy_timeout((*db)->handle(), 2000);
  try {
    // One read transaction: the whole export sees one state of the database.
    if (auto s = (*db)->exec("BEGIN"); !s) throw std::runtime_error(s.error().message);
    run_row(**db, job->run);  // 404 while an error reply is still possible
  } catch (const ApiError& e) {
    return reply(http::Response::error(e.status, e.what(), e.field));
  } catch (const std::exception& e) {
    return reply(http::Response::error(500, std::string("export: ") + e.what()));
  }
  http::Response head;
  head.content_type = export_content_type(job->format);
  head.headers.push_back(
      {"Content-Disposition", "attachment; filename=\"run-" + std::to_string(job->run) + "." + job->format + "\""});
  boost::asio::post(io_, [job, head] {
    job->body = std::exchange(job->ex, nullptr)->chunked(head);
    if (!job->body) return job->cancel();
    job->body->on_close([job] { job->cancel(); });
  });
  BodySink<Job> sink(io_, job);
  try {
    export_run(**db, job->run, job->format, sink);
    boost::asio::post(io_, [job] {
      if (job->body) job->body->end();
    });
    return "done";
  } catch (const ExportCancelled&) {
    return "cancelled: the client went away";  // or rigd stops: nothing more to send
  } catch (const std::exception& e) {
    boost::asio::post(io_, [job] {
      if (job->body) job->body->abort();
    });
    return std::string("failed midway (the body was cut short): ") + e.what();
  }
}

}  // namespace rig::api
