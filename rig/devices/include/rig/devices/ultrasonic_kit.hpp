#pragma once
// Role interface of the ultrasonic eval kit, and its driver for batrig's kit protocol v1
// (protocols/docs/evalkit.md) over a serial link. Records arrive through a sink with the kit's
// timestamp (in the record) and the host's arrival time; text (Red Swallow) and binary modes are
// both decoded, and garbled lines or frames are counted, never fatal. Send-and-wait for commands,
// each with a timeout; "#rig err" replies come back as Rejected with the kit's reason.
// Threading: I/O thread only.

#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/evalkit.hpp"
#include "protocols/redswallow.hpp"
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"
#include "rig/transport/serial_stream.hpp"

namespace rig::devices {

struct KitRecord {
  protocols::RsRecord record;
  int first_sample = 0;    ///< index of record.iq[0] in the full record (readout window)
  uint64_t time_us = 0;    ///< exact kit time in binary mode; from the float32 field in text mode
  double host_time_s = 0;  ///< steady-clock arrival time on the host
};

struct KitSettings {
  int odr_div = 2, samples = 340, first = 0, count = 0;
  bool binary = true;
  std::vector<protocols::evalkit::Slot> sequence{{0, 1, 0}, {1, 0, 0}};
};

struct KitStats {
  uint64_t records = 0, bad_lines = 0, bad_frames = 0;
};

class RedSwallowKit {
 public:
  using Done = std::function<void(Status)>;
  using Sink = std::function<void(const KitRecord&)>;

  RedSwallowKit(boost::asio::io_context& io, std::string path, unsigned baud = 921600);
  ~RedSwallowKit();

  /// Opens the port, stops any stream, identifies the kit (sensors and their f_op).
  void connect(Done done);
  /// Mode, configuration and sequence; then reads the timing rules for them.
  void configure(const KitSettings& s, Done done);
  /// Streams `count` sequences (none: until stop) at `period_us` (none: back to back).
  void start(std::optional<uint32_t> count, std::optional<uint32_t> period_us, Sink sink, Done started);
  void stop(Done done);
  void close();
  /// Completes when a counted stream has ended ("#rig done").
  void on_stream_end(std::function<void(uint64_t records)> f) { on_done_ = std::move(f); }

  const protocols::evalkit::HelloReply& identity() const { return hello_; }
  const protocols::evalkit::TimingReply& timing() const { return timing_; }
  const protocols::RsHeader& header() const { return parser_.header(); }
  const KitStats& stats() const { return stats_; }
  Lifecycle lifecycle() const { return lifecycle_; }
  /// Degraded for 5 s after a corrupt record (bad CRC or garbled line); faults as they happened.
  Health health() const;
  /// A command timed out or the link failed: the kit's state is unknown until a reconnect.
  /// (Corrupt records alone degrade health() but leave the link usable.)
  bool needs_resync() const { return health_.level != HealthLevel::kOk; }

 private:
  struct Pending {
    std::string line;
    std::function<void(Result<protocols::evalkit::Reply>)> done;
  };
  void request(std::string line, std::function<void(Result<protocols::evalkit::Reply>)> done);
  void send_next();
  void on_data(std::string_view b);
  void on_text(const std::string& line);
  void fail_all(const Error& e);

  boost::asio::io_context& io_;
  std::string path_;
  unsigned baud_;
  transport::SerialStream link_;
  boost::asio::steady_timer timeout_;
  protocols::evalkit::KitStreamDecoder decoder_;
  protocols::RedSwallowParser parser_;
  std::deque<Pending> queue_;
  bool in_flight_ = false;
  Sink sink_;
  std::function<void(uint64_t)> on_done_;
  protocols::evalkit::HelloReply hello_;
  protocols::evalkit::TimingReply timing_;
  KitSettings settings_;
  KitStats stats_;
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  Health health_;
  double last_bad_s_ = -1e9;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::devices
