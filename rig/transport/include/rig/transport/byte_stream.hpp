#pragma once
// The byte-stream seam between a line- or frame-oriented driver and its link: a serial port
// (SerialStream), or in tests a scripted device (tests/support/scripted_stream.hpp).
//
// Contract for every implementation:
//  * open() does not block beyond the OS open; its failure is returned (Disconnected: cannot
//    open; Permanent: the port refused a setting).
//  * After start(), received bytes go to on_data in order, in chunks of any size (a line or a
//    frame may be split anywhere); the driver does its own framing.
//  * write() queues bytes; they go out in order, unchanged. Writes to a closed stream are dropped.
//  * A read or write failure goes to on_error once (Disconnected) and the stream closes itself.
//  * close() is silent: no callback fires for it, and none for anything started before it.
//  * Callbacks run on the io_context's thread, never inside open(), start(), write() or close().
// Threading: the io_context's thread only.

#include <functional>
#include <string>
#include <string_view>

#include "rig/core/result.hpp"

namespace rig::transport {

class ByteStream {
 public:
  using OnData = std::function<void(std::string_view)>;
  using OnError = std::function<void(const Error&)>;

  virtual ~ByteStream() = default;
  virtual Status open(const std::string& path, unsigned baud) = 0;
  virtual void start(OnData on_data, OnError on_error) = 0;
  virtual void write(std::string bytes) = 0;
  virtual void close() = 0;
  virtual bool is_open() const = 0;
};

}  // namespace rig::transport
