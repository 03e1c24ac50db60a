#pragma once
// Test support: runs one io_context on the test thread until an event has happened (a completion
// fired, a state was reached). The limit only bounds a failure: a hang fails the test (REQUIRE)
// instead of blocking it; nothing waits for a fixed time.

#include <catch2/catch.hpp>

#include <boost/asio/io_context.hpp>
#include <chrono>
#include <functional>
#include <optional>

#include "rig/core/result.hpp"

namespace rig::test {

struct IoHarness {
  boost::asio::io_context io;

  void until(const std::function<bool()>& pred, double limit_s = 30) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
    while (!pred() && std::chrono::steady_clock::now() < end) {
      io.restart();
      io.run_for(std::chrono::milliseconds(10));
    }
    REQUIRE(pred());
  }
  /// Starts `op` with a completion and runs until it fired; returns what it reported.
  Status wait(const std::function<void(std::function<void(Status)>)>& op, double limit_s = 30) {
    std::optional<Status> r;
    op([&](Status s) { r = std::move(s); });
    until([&] { return r.has_value(); }, limit_s);
    return *r;
  }
};

}  // namespace rig::test
