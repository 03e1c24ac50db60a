#pragma once
// How late the I/O thread runs: a timer due every kPeriodS measures by how much it fired late.
// A busy host shows here (and in /metrics) before it shows anywhere else; a point reports the
// longest stall during its recording. Threading: I/O thread only.

#include <array>
#include <cstdint>
#include <memory>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

namespace rig::daemon {

class LoopMonitor {
 public:
  static constexpr double kPeriodS = 0.02;
  /// Upper bounds of the lateness histogram [s]; the last bucket is +Inf.
  static constexpr std::array<double, 9> kBuckets = {0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5};

  explicit LoopMonitor(boost::asio::io_context& io);
  void start();
  void stop();

  /// The longest lateness since the last reset_max() [s].
  double max_since_reset() const { return max_; }
  void reset_max() { max_ = 0; }
  /// Cumulative counts per bucket (Prometheus "le" semantics; the last is +Inf), sum and count.
  const std::array<uint64_t, kBuckets.size() + 1>& buckets() const { return counts_; }
  double sum_s() const { return sum_; }
  uint64_t count() const { return n_; }

 private:
  void arm();
  std::unique_ptr<boost::asio::steady_timer> timer_;
  std::array<uint64_t, kBuckets.size() + 1> counts_{};
  double max_ = 0, sum_ = 0;
  uint64_t n_ = 0;
  bool running_ = false;
};

}  // namespace rig::daemon
