#pragma once
// The rig's status pushed to every event stream as an `event: status` whenever it changed:
// shortly after each event (coalesced over 50 ms), and at a 1 s tick for values that change
// without an event (the stand's position while it moves, a run's ETA). The page needs no
// polling. Threading: made, run and destroyed on the I/O thread.

#include <string>

#include <boost/asio/steady_timer.hpp>

#include "rig/api/api.hpp"

namespace rig::api {

class StatusPush {
 public:
  explicit StatusPush(ApiContext& ctx);
  ~StatusPush();
  StatusPush(const StatusPush&) = delete;
  StatusPush& operator=(const StatusPush&) = delete;

  /// A stream connected (and was sent the current status itself).
  void stream_opened();

 private:
  void push_soon();
  void on_tick();
  void push_if_changed();

  ApiContext& ctx_;
  boost::asio::steady_timer soon_, tick_;
  bool soon_pending_ = false;
  int sub_ = 0;
  std::string last_;  ///< the last snapshot pushed (a new stream gets its own on connect)
};

}  // namespace rig::api
