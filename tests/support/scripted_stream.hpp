#pragma once
// Test support: a scripted device behind the ByteStream seam, so a driver runs against a
// transcript without rig-sim. The script is a list of steps, consumed in order: "the host writes
// exactly these bytes → the device replies with those" (a reply may be empty: the device stays
// silent). Standing rules answer writes that may come at any time (Grbl's '?' status polls)
// without consuming the script. Faults: inject() sends bytes unprompted (garbage, an alarm, a
// banner), drop() makes the port vanish (Disconnected to the driver, as SerialStream reports it).
// Replies arrive later on the io_context, like bytes from a real port, optionally split into
// small chunks. Writes that match nothing are recorded for the test to check.
// Threading: the io_context's thread only.

#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>

#include "rig/transport/byte_stream.hpp"

namespace rig::test {

class ScriptedStream final : public transport::ByteStream {
 public:
  explicit ScriptedStream(boost::asio::io_context& io) : io_(io) {}
  ~ScriptedStream() override { *alive_ = false; }

  /// Next step: the host must write `bytes`; the device answers `reply` (empty: silence).
  ScriptedStream& expect(std::string bytes, std::string reply = {});
  /// Any time the host writes `bytes`, the device answers with `reply()`.
  ScriptedStream& always(std::string bytes, std::function<std::string()> reply);
  /// Delivers replies in chunks of at most `n` bytes (0: whole), to exercise reassembly.
  void split_replies(std::size_t n) { chunk_ = n; }
  /// The device sends `bytes` unprompted.
  void inject(std::string bytes);
  /// The port vanishes: the driver's on_error gets Disconnected, and the stream is closed.
  void drop();
  /// open() fails with this error from now on.
  void refuse_open(Error e) { refuse_ = std::move(e); }

  std::size_t steps_left() const { return script_.size(); }
  const std::vector<std::string>& unexpected() const { return unexpected_; }
  const std::vector<std::string>& written() const { return written_; }

  Status open(const std::string& path, unsigned baud) override;
  void start(OnData on_data, OnError on_error) override;
  void write(std::string bytes) override;
  void close() override;
  bool is_open() const override { return open_; }

 private:
  struct Step {
    std::string expect, reply;
  };
  struct Rule {
    std::string bytes;
    std::function<std::string()> reply;
  };
  void deliver(std::string bytes);

  boost::asio::io_context& io_;
  std::deque<Step> script_;
  std::vector<Rule> rules_;
  std::vector<std::string> unexpected_, written_;
  std::optional<Error> refuse_;
  OnData on_data_;
  OnError on_error_;
  bool open_ = false;
  std::size_t chunk_ = 0;
  uint64_t gen_ = 0;  // bumped on close: replies in flight to a closed port are dropped
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace rig::test
