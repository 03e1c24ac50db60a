#pragma once
// LinearStage over Grbl 1.1 (protocols/grbl.hpp, protocols/docs/grbl-notes.md): send-and-wait,
// one line in flight, real-time bytes written at once, status polled at 5 Hz while connected.
// Connect flushes, sends a soft reset and synchronises on the banner (never trusts an open-time
// banner). A move is "G90 G1 …" followed by a "G4 P0.01" barrier whose ok means the motion has
// ended. Alarms fault the device and fail everything pending; a reset banner nobody asked for is
// a controller reset (Disconnected for what was pending). Every request has a timeout.

#include <deque>
#include <memory>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/grbl.hpp"
#include "rig/devices/linear_stage.hpp"
#include "rig/transport/serial_stream.hpp"

namespace rig::devices {

struct GrblConfig {
  std::string path;
  unsigned baud = 115200;
  bool has_z = false;
  StageLimits limits;
  double command_timeout_s = 2.0;
  double homing_timeout_s = 60.0;
  double poll_period_s = 0.2;
};

class GrblLinearStage final : public LinearStage {
 public:
  GrblLinearStage(boost::asio::io_context& io, GrblConfig cfg);
  ~GrblLinearStage() override;

  void connect(Done done) override;
  void home(Done done) override;
  void unlock(Done done) override;
  void move_to(double x_mm, std::optional<double> z_mm, double feed_mm_min, Done done) override;
  void feed_hold() override;
  void reset(Done done) override;
  void close() override;
  /// A raw line (technician console, tests): its ok or error:N.
  void command(std::string line, Done done, double timeout_s = 0);

  StageState state() const override { return state_; }
  Lifecycle lifecycle() const override { return lifecycle_; }
  /// Degraded for 5 s after a garbled line (a corrupted reply may have been an "ok"), with the
  /// line; faults and timeouts as they happened.
  Health health() const override;
  uint64_t garbled_lines() const { return garbled_; }
  /// A command timed out, an alarm or a reset happened: replies may be lost or misread, so
  /// resynchronise (soft reset, home) before moving again. Garbled lines alone don't.
  bool needs_resync() const { return health_.level != HealthLevel::kOk; }
  const StageLimits& limits() const override { return cfg_.limits; }
  bool supports_z() const override { return cfg_.has_z; }

 private:
  struct Pending {
    std::string line;
    Done done;
    double timeout_s;
  };
  void on_data(std::string_view b);
  void on_line(std::string_view line);
  void send_next();
  void complete_head(Status s);
  void fail_all(const Error& e);
  void poll();
  void fault(std::string reason);

  boost::asio::io_context& io_;
  GrblConfig cfg_;
  transport::SerialStream link_;
  boost::asio::steady_timer timeout_, poll_timer_, sync_timer_;
  std::string rx_;
  std::deque<Pending> queue_;
  bool in_flight_ = false;
  Done on_banner_;  // a reset we asked for
  StageState state_;
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  Health health_;
  uint64_t garbled_ = 0;
  bool synced_ = false;  ///< a banner was seen since the port was opened
  double last_garbled_s_ = -1e9;
  std::string last_garbled_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::devices
