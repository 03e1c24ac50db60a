#pragma once
// Send-and-wait for the request/response drivers (Grbl stand, eval kit, Crazyflie): requests go
// out one at a time, in order; each has its own timeout on the io_context and, over a lossy link,
// a number of resends. The driver hands replies in with offer() or complete(); close and
// disconnect fail everything pending with fail_all(). Every request completes exactly once.
//
// Liveness: a timer or a completion that arrives after the queue was destroyed, or for a request
// that fail_all() already failed, does nothing. A completion callback may destroy the driver that
// owns the queue; the queue then touches nothing more.
// Threading: the io_context's thread only; nothing blocks. Errors are values (rig/core/result.hpp).

#include <deque>
#include <functional>
#include <iterator>
#include <memory>
#include <string>
#include <utility>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "rig/core/result.hpp"
#include "rig/core/time.hpp"

namespace rig::devices {

template <class Reply>
class RequestQueue {
 public:
  using Done = std::function<void(Result<Reply>)>;
  using Match = std::function<bool(const Reply&)>;

  struct Request {
    std::string label;           ///< names it in errors: the line sent, "port 5 channel 1"
    std::function<void()> send;  ///< writes it to the link; called again for each resend
    double timeout_s = 1.0;      ///< per try
    int resends = 0;             ///< after a timeout, before failing (idempotent requests only)
    Match match;                 ///< which reply answers it; empty: whatever the driver completes it with
    Done done;
  };
  /// The error a request fails with when its last try went unanswered; the driver may note it
  /// in its health here.
  using TimeoutError = std::function<Error(const Request&)>;

  RequestQueue(boost::asio::io_context& io, TimeoutError on_timeout) : timer_(io), on_timeout_(std::move(on_timeout)) {}
  ~RequestQueue() { *alive_ = false; }
  RequestQueue(const RequestQueue&) = delete;
  RequestQueue& operator=(const RequestQueue&) = delete;

  void push(Request r) {
    queue_.push_back(std::move(r));
    send_next();
  }

  /// Queues `r` ahead of everything waiting (not of the request in flight): a driver's own
  /// resynchronisation after a reset goes out before the callers' requests.
  void push_front(Request r) {
    queue_.insert(in_flight() ? std::next(queue_.begin()) : queue_.begin(), std::move(r));
    send_next();
  }

  /// A reply: completes the request in flight if it matches. False when nobody waits for it.
  bool offer(const Reply& r) {
    const Request* h = in_flight();
    if (!h || (h->match && !h->match(r))) return false;
    return complete(r);
  }

  /// Completes the request in flight with a reply or an error. False when none is in flight
  /// (e.g. a late reply after its request timed out).
  bool complete(Result<Reply> r) {
    if (!in_flight()) return false;
    stop_timer();
    Request head = pop();
    finish(head.done, std::move(r));
    return true;
  }

  /// Fails the request in flight and everything queued with `e` (close, disconnect, alarm).
  void fail_all(const Error& e) {
    stop_timer();
    auto q = std::exchange(queue_, {});
    for (auto& p : q) p.done(e);  // q is ours: safe even if a callback destroys the owner
  }

  /// While held, queued requests wait (Grbl: until the banner answers a soft reset).
  void hold() { held_ = true; }
  void release() {
    held_ = false;
    send_next();
  }

  /// The request awaiting its reply, or null.
  const Request* in_flight() const { return in_flight_ && !queue_.empty() ? &queue_.front() : nullptr; }
  bool idle() const { return queue_.empty(); }

 private:
  void send_next() {
    if (in_flight_ || held_ || queue_.empty()) return;
    in_flight_ = true;
    const uint64_t gen = ++gen_;
    auto alive = alive_;
    const auto send = queue_.front().send;  // a copy: a failing send may clear the queue under it
    send();
    if (!*alive || gen != gen_) return;  // the send failed the link, and with it this request
    timer_.expires_after(seconds(queue_.front().timeout_s));
    timer_.async_wait([this, alive, gen](boost::system::error_code ec) {
      if (!ec && *alive && gen == gen_) expired();
    });
  }

  void expired() {
    in_flight_ = false;
    if (queue_.front().resends-- > 0) return send_next();  // the request or its reply was lost
    Request head = pop();
    const Error e = on_timeout_(head);
    finish(head.done, e);
  }

  void stop_timer() {
    ++gen_;  // a timer already due is stale now
    in_flight_ = false;
    timer_.cancel();
  }

  Request pop() {
    Request r = std::move(queue_.front());
    queue_.pop_front();
    return r;
  }

  void finish(Done& done, Result<Reply> r) {
    auto alive = alive_;
    done(std::move(r));
    if (*alive) send_next();
  }

  boost::asio::steady_timer timer_;
  TimeoutError on_timeout_;
  std::deque<Request> queue_;
  bool in_flight_ = false, held_ = false;
  uint64_t gen_ = 0;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::devices
