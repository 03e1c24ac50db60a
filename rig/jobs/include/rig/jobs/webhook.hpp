#pragma once
// Webhooks for job results: an HTTP POST of a JSON summary to each of a job's URLs, retried with
// exponential back-off (base, 2 × base, 4 × base, …) until one answers 2xx or the attempts run
// out; each delivery's outcome (attempts, the last status or error) goes to a callback so the
// caller can record it. One worker thread with its own queue, so neither the I/O thread nor a
// sweep waits on a slow receiver.
// Threading: post() from any thread; `done` runs on the worker thread (rigd posts it to its
// io_context); the destructor cuts back-offs short (what is queued gets one last attempt) and
// joins. Errors: in the Delivery passed to `done`.

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

namespace rig::jobs {

struct Delivery {
  std::string url;
  nlohmann::json body;
  int attempts = 0;
  int status = 0;     ///< the last HTTP status (0: none came)
  std::string error;  ///< empty when delivered
  bool delivered() const { return error.empty(); }
};

struct WebhookPolicy {
  int max_attempts = 5;
  std::chrono::milliseconds base_backoff{2000};
  double timeout_s = 10;  ///< per attempt
};

class WebhookSender {
 public:
  using Done = std::function<void(const Delivery&)>;
  WebhookSender(WebhookPolicy policy, Done done);
  ~WebhookSender();
  void post(std::string url, nlohmann::json body);

 private:
  void run();
  void deliver(Delivery& d);
  WebhookPolicy policy_;
  Done done_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<Delivery> queue_;
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace rig::jobs
