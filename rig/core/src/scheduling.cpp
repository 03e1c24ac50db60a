#include "rig/core/scheduling.hpp"

#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdlib>
#include <cstring>

namespace rig {

namespace {

const char* policy_name(SchedPolicy p) {
  switch (p) {
    case SchedPolicy::kFifo:
      return "fifo";
    case SchedPolicy::kRr:
      return "rr";
    case SchedPolicy::kOff:
      return "off";
  }
  return "?";
}

// Per-thread nice (Linux: PRIO_PROCESS with a thread id applies to that thread only).
bool set_thread_nice(int nice) {
  return ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), nice) == 0;
}

int thread_nice() {
  errno = 0;
  const int n = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
  return errno == 0 ? n : 0;
}

}  // namespace

std::string SchedRequest::to_string() const {
  std::string s = policy_name(policy);
  if (policy != SchedPolicy::kOff) s += ":" + std::to_string(priority);
  return s;
}

Result<SchedRequest> parse_sched(std::string_view text) {
  SchedRequest r;
  const auto colon = text.find(':');
  const std::string_view name = text.substr(0, colon);
  if (name == "fifo") {
    r.policy = SchedPolicy::kFifo;
  } else if (name == "rr") {
    r.policy = SchedPolicy::kRr;
  } else if (name == "off") {
    r.policy = SchedPolicy::kOff;
  } else {
    return Error{Errc::kInvalidArgument,
                 "scheduling '" + std::string(text) + "': the policy must be fifo, rr or off (optionally :PRIORITY)"};
  }
  if (colon != std::string_view::npos) {
    const std::string_view p = text.substr(colon + 1);
    int v = 0;
    const auto [end, ec] = std::from_chars(p.data(), p.data() + p.size(), v);
    if (ec != std::errc() || end != p.data() + p.size() || v < 1 || v > 99 || r.policy == SchedPolicy::kOff)
      return Error{Errc::kInvalidArgument,
                   "scheduling '" + std::string(text) + "': the priority must be 1–99, after fifo or rr"};
    r.priority = v;
  }
  return r;
}

Result<SchedRequest> resolve_sched(const std::string* flag, const SchedRequest& configured) {
  if (flag) {
    auto r = parse_sched(*flag);
    if (!r) return Error{r.error().code, "--sched: " + r.error().message};
    return r;
  }
  if (const char* env = std::getenv("RIG_SCHED"); env && *env) {
    auto r = parse_sched(env);
    if (!r) return Error{r.error().code, "RIG_SCHED: " + r.error().message};
    return r;
  }
  return configured;
}

SchedOutcome elevate_this_thread(const SchedRequest& req, int offset) {
  SchedOutcome out;
  if (req.policy == SchedPolicy::kOff) {
    out.nice = thread_nice();
    out.summary = "normal priority (elevated scheduling off)";
    return out;
  }
  const int policy = req.policy == SchedPolicy::kFifo ? SCHED_FIFO : SCHED_RR;
  const char* name = req.policy == SchedPolicy::kFifo ? "SCHED_FIFO" : "SCHED_RR";
  sched_param sp{};
  sp.sched_priority = std::clamp(req.priority - offset, 1, 99);
  // pid 0: the calling thread (Linux schedules threads, not processes).
  if (::sched_setscheduler(0, policy | SCHED_RESET_ON_FORK, &sp) == 0) {
    out.realtime = true;
    out.summary = std::string(name) + " priority " + std::to_string(sp.sched_priority);
    return out;
  }
  const std::string why = std::string(name) + " not permitted: " + std::strerror(errno);
  if (set_thread_nice(SchedRequest::kFallbackNice)) {
    out.nice = SchedRequest::kFallbackNice;
    out.summary = "nice " + std::to_string(out.nice) + " (" + why + ")";
  } else {
    out.nice = thread_nice();
    out.summary = "normal priority (" + why + "; nice " + std::to_string(SchedRequest::kFallbackNice) +
                  " refused: " + std::strerror(errno) + ")";
  }
  return out;
}

}  // namespace rig
