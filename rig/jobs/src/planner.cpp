#include "rig/jobs/planner.hpp"

#include <algorithm>

namespace rig::jobs {
namespace {

std::optional<Instant> fire_after(const JobSpec& j, Instant t) {
  if (!j.when) return std::nullopt;
  auto f = next_fire(*j.when, j.time_zone, t);
  return f ? f.value() : std::nullopt;  // a bad zone was refused when the job was loaded
}

/// Moves due times up to `now` into the state: the latest within the window becomes pending,
/// the rest are missed.
void collect_due(const JobSpec& j, JobState& st, Instant now, std::vector<Action>& out) {
  if (!st.seen_until) {
    st.seen_until = now;  // a new job: its schedule starts now
    return;
  }
  for (auto due = fire_after(j, *st.seen_until); due && *due <= now; due = fire_after(j, *due)) {
    st.seen_until = *due;
    if (st.pending) out.push_back({Action::kMissed, j.name, *st.pending, "a later due time came first"});
    st.pending = *due;
    st.deferral_recorded = false;
  }
  st.seen_until = std::max(*st.seen_until, now);
  if (st.pending && now > *st.pending + j.window) {
    out.push_back({Action::kMissed, j.name, *st.pending,
                   "its window of " + std::to_string(j.window.count()) + " s closed before it could start"});
    st.pending.reset();
  }
}

}  // namespace

std::vector<Action> plan(const std::vector<JobSpec>& jobs, std::map<std::string, JobState>& states, Instant now,
                         bool rig_free, const std::string& busy_why) {
  std::vector<Action> out;
  const JobSpec* best = nullptr;
  for (const auto& j : jobs) {
    if (!j.enabled) continue;
    JobState& st = states[j.name];
    collect_due(j, st, now, out);
    if (!st.pending) continue;
    const auto& bst = best ? states[best->name] : st;
    if (!best || j.priority > best->priority || (j.priority == best->priority && *st.pending < *bst.pending)) best = &j;
  }
  for (const auto& j : jobs) {
    JobState& st = states[j.name];
    if (!j.enabled || !st.pending) continue;
    if (rig_free && &j == best) {
      out.push_back({Action::kStart, j.name, *st.pending, ""});
      st.pending.reset();
    } else if (!st.deferral_recorded) {
      out.push_back({Action::kDefer, j.name, *st.pending, rig_free ? "another job goes first" : busy_why});
      st.deferral_recorded = true;
    }
  }
  return out;
}

std::optional<Instant> next_wake(const std::vector<JobSpec>& jobs, const std::map<std::string, JobState>& states) {
  std::optional<Instant> wake;
  auto earliest = [&](Instant t) { wake = wake ? std::min(*wake, t) : t; };
  for (const auto& j : jobs) {
    if (!j.enabled) continue;
    const auto it = states.find(j.name);
    if (it == states.end() || !it->second.seen_until) continue;
    if (auto due = fire_after(j, *it->second.seen_until)) earliest(*due);
    if (it->second.pending) earliest(*it->second.pending + j.window + std::chrono::seconds(1));
  }
  return wake;
}

}  // namespace rig::jobs
