// Elevated scheduling: the spellings --sched, RIG_SCHED and benches accept, which one wins, and
// that asking never fails (it reports what the thread got).
#include <catch2/catch.hpp>

#include <sched.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <unistd.h>

#include <thread>

#include "rig/core/scheduling.hpp"

using rig::parse_sched;
using rig::SchedPolicy;

TEST_CASE("scheduling spellings: policy and optional priority, errors name the problem") {
  CHECK(parse_sched("fifo").value().policy == SchedPolicy::kFifo);
  CHECK(parse_sched("fifo").value().priority == rig::SchedRequest::kDefaultPriority);
  CHECK(parse_sched("rr:30").value().policy == SchedPolicy::kRr);
  CHECK(parse_sched("rr:30").value().priority == 30);
  CHECK(parse_sched("off").value().policy == SchedPolicy::kOff);
  CHECK(parse_sched("rr:30").value().to_string() == "rr:30");
  CHECK(parse_sched("off").value().to_string() == "off");
  for (const char* bad : {"", "idle", "fifo:0", "fifo:100", "fifo:x", "off:5", "fifo:10:1"}) {
    INFO(bad);
    const auto r = parse_sched(bad);
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error().message, Catch::Contains(bad));
  }
}

TEST_CASE("the flag beats RIG_SCHED, which beats the bench's setting") {
  rig::SchedRequest bench;
  bench.policy = SchedPolicy::kRr;
  ::unsetenv("RIG_SCHED");
  CHECK(rig::resolve_sched(nullptr, bench).value().policy == SchedPolicy::kRr);
  ::setenv("RIG_SCHED", "off", 1);
  CHECK(rig::resolve_sched(nullptr, bench).value().policy == SchedPolicy::kOff);
  const std::string flag = "fifo:12";
  CHECK(rig::resolve_sched(&flag, bench).value().priority == 12);
  ::setenv("RIG_SCHED", "sometimes", 1);
  const auto bad = rig::resolve_sched(nullptr, bench);
  REQUIRE_FALSE(bad);
  CHECK_THAT(bad.error().message, Catch::StartsWith("RIG_SCHED: "));
  ::unsetenv("RIG_SCHED");
}

TEST_CASE("asking for elevated scheduling reports what the thread got, and touches only that thread") {
  const int nice_before = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
  rig::SchedOutcome got;
  int policy = -1, nice = 0;  // what the kernel says the worker thread has afterwards
  std::thread t([&] {
    got = rig::elevate_this_thread(parse_sched("fifo:5").value());
    policy = ::sched_getscheduler(0) & ~SCHED_RESET_ON_FORK;
    nice = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
  });
  t.join();
  CHECK_FALSE(got.summary.empty());
  if (got.realtime) {
    CHECK(got.summary == "SCHED_FIFO priority 5");
    CHECK(policy == SCHED_FIFO);
  } else {
    CHECK_THAT(got.summary, Catch::Contains("SCHED_FIFO not permitted"));  // the fallback says why
    CHECK(policy == SCHED_OTHER);
    CHECK(nice == got.nice);  // nice -10, or unchanged where that was refused too
  }
  CHECK(::sched_getscheduler(0) == SCHED_OTHER);  // this thread is as it was
  CHECK(::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid())) == nice_before);
  const auto off = rig::elevate_this_thread(parse_sched("off").value());
  CHECK_FALSE(off.realtime);
  CHECK_THAT(off.summary, Catch::Contains("off"));
}
