#pragma once
// Where an export's bytes go as the exporter reads rows: buffered into chunks of kChunkBytes,
// each handed to emit() (a string for tests and small uses; a chunked HTTP body for rigd, whose
// emit blocks until the client has taken enough, so memory stays bounded by the run's size).
// Threading: one producer thread. Errors: emit may throw ExportCancelled (the client went away)
// to stop the exporter.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace rig::api {

struct ExportCancelled : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class ExportSink {
 public:
  static constexpr std::size_t kChunkBytes = 64 << 10;
  virtual ~ExportSink() = default;
  void write(std::string_view s) {
    buf_.append(s);
    if (buf_.size() >= kChunkBytes) flush();
  }
  /// Emits what is buffered; the export is complete.
  void finish() {
    if (!buf_.empty()) flush();
  }

 protected:
  virtual void emit(std::string chunk) = 0;

 private:
  void flush() {
    std::string c;
    c.swap(buf_);
    buf_.reserve(kChunkBytes + 4096);
    emit(std::move(c));
  }
  std::string buf_;
};

/// Everything in one string.
class StringSink final : public ExportSink {
 public:
  std::string text;

 protected:
  void emit(std::string chunk) override { text += chunk; }
};

}  // namespace rig::api
