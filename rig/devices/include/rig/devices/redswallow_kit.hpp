#pragma once
// The ultrasonic eval kit's driver: batrig's kit protocol v1 (protocols/docs/evalkit.md,
// protocols/evalkit.hpp) over a byte stream (a serial port by default; tests script one).
// Records arrive through a sink with the kit's timestamp (µs, in the record) and the host's
// arrival time (rig::steady_now_s); text (Red Swallow) and binary modes are both decoded, and
// garbled lines or frames are counted, never fatal.
//
// Send-and-wait for commands, one in flight (request_queue.hpp), each with a timeout (2 s by
// default). Every operation completes exactly once, on the I/O thread, with a Status: Rejected
// ("#rig err N": the kit's code and reason), Timeout, Transient (an unparsable reply), Permanent
// (an unexpected reply), Disconnected (port gone or not open), Cancelled (close()).
// Threading: I/O thread only; no call blocks.

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>

#include "protocols/evalkit.hpp"
#include "protocols/redswallow.hpp"
#include "rig/core/health.hpp"
#include "rig/core/result.hpp"
#include "rig/devices/request_queue.hpp"
#include "rig/transport/byte_stream.hpp"

namespace rig::devices {

struct KitRecord {
  protocols::RsRecord record;
  int first_sample = 0;    ///< index of record.iq[0] in the full record (readout window)
  uint64_t time_us = 0;    ///< exact kit time in binary mode; from the float32 field in text mode
  double host_time_s = 0;  ///< steady-clock arrival time on the host
};

struct KitSettings {
  int odr_div = 2, samples = protocols::kRsMaxSamples, first = 0, count = 0;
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

  /// Over the serial port at `path`.
  RedSwallowKit(boost::asio::io_context& io, std::string path, unsigned baud = 921600);
  /// Over any byte stream (opened at path, baud on connect).
  RedSwallowKit(boost::asio::io_context& io, std::unique_ptr<transport::ByteStream> link, std::string path,
                unsigned baud = 921600, double command_timeout_s = 2.0);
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
  using Requests = RequestQueue<protocols::evalkit::Reply>;
  void request(std::string line, Requests::Done done);
  boost::asio::awaitable<Result<protocols::evalkit::Reply>> ask(const std::string& line);
  boost::asio::awaitable<Status> connect_sequence(std::shared_ptr<bool> alive);
  boost::asio::awaitable<Status> configure_sequence(std::shared_ptr<bool> alive, std::vector<std::string> lines);
  Error timed_out(const Requests::Request& r);
  void on_data(std::string_view b);
  void on_text(const std::string& line);

  boost::asio::io_context& io_;
  std::string path_;
  unsigned baud_;
  std::unique_ptr<transport::ByteStream> link_;
  double command_timeout_s_;
  Requests requests_;
  protocols::evalkit::KitStreamDecoder decoder_;
  protocols::RedSwallowParser parser_;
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
