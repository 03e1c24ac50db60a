#include "rig/daemon/event_bus.hpp"

#include "rig/core/time.hpp"

namespace rig::daemon {

void EventBus::emit(const std::string& kind, const nlohmann::json& data, const std::string& who, bool store) {
  Event e{next_event_++, iso_utc_now(), kind, data, who};
  if (store) store_.log_event(run_, kind, who, data);
  recent_.push_back(e);
  if (recent_.size() > kRing) recent_.pop_front();
  for (auto it = listeners_.begin(); it != listeners_.end();) {
    auto next = std::next(it);  // a listener may unsubscribe itself
    it->second(e);
    it = next;
  }
}

int EventBus::subscribe(Listener l) {
  listeners_[next_listener_] = std::move(l);
  return next_listener_++;
}

void EventBus::unsubscribe(int id) {
  listeners_.erase(id);
}

}  // namespace rig::daemon
