#pragma once
// The daemon's event stream. Every state change, progress step, point result, prompt, operator
// action, fault and command is an Event; the SSE stream and the console reporter are listeners.
// Emitters announce events about rows ("point", "finished") only once the writer has confirmed
// the commit (SweepRunner does), so a client reacting to them finds the data.
// The last kRing events stay for a client that reconnects (Last-Event-ID); events that belong in
// a run's audit log are also written to its events table.
//
// Threading: I/O thread only. Listeners run inline in emit(), in subscription order; a listener
// may unsubscribe itself. Nothing blocks: the audit row is a writer job.

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/storage/run_writer.hpp"

namespace rig::daemon {

struct Event {
  uint64_t id = 0;
  std::string at;    ///< ISO 8601 UTC
  std::string kind;  ///< state, progress, point, prompt, operator, fault, command, changeover
  nlohmann::json data;
  std::string who = "rigd";  ///< who caused it (a token's holder, "rigd --run", the page); not sent
  nlohmann::json to_json() const { return {{"id", id}, {"at", at}, {"kind", kind}, {"data", data}}; }
};

class EventBus {
 public:
  using Listener = std::function<void(const Event&)>;
  static constexpr std::size_t kRing = 256;

  explicit EventBus(storage::RunWriter& store) : store_(store) {}

  /// The run whose audit log stored events go to (0: none).
  void set_run(int64_t run) { run_ = run; }
  /// Sends the event to every listener now; with `store`, also into the run's audit log.
  void emit(const std::string& kind, const nlohmann::json& data, const std::string& who = "rigd", bool store = true);
  int subscribe(Listener l);
  void unsubscribe(int id);
  const std::deque<Event>& recent() const { return recent_; }

 private:
  storage::RunWriter& store_;
  int64_t run_ = 0;
  uint64_t next_event_ = 1;
  int next_listener_ = 1;
  std::map<int, Listener> listeners_;
  std::deque<Event> recent_;
};

}  // namespace rig::daemon
