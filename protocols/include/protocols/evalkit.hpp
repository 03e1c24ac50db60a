#pragma once
// batrig eval-kit protocol, version 1: the host command channel of the rig's own kit firmware
// (built on SonicLib). TDK publishes no host→kit protocol, so this grammar is batrig's, not a
// vendor interface; protocols/docs/evalkit.md is its reference and golden vectors pin it.
//
// Host → kit: one line, '!' first, at most 80 characters, '\n' (an optional '\r' is ignored).
// Kit → host: replies are '#rig …' lines (a Red Swallow parser sees them as comments); data are
// Red Swallow chlog lines (text mode) or CRC-checked binary frames (binary mode).
// Sans-I/O: parse/format functions and an incremental frame decoder; no clocks, no sockets.
// Errors: parse functions return an EvalKitError value with a code and a reason, never throw.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "protocols/evalkit_wire.h"
#include "protocols/redswallow.hpp"

namespace rig::protocols::evalkit {

inline constexpr int kProtocolVersion = EVALKIT_PROTOCOL_VERSION;
inline constexpr std::size_t kMaxLine = EVALKIT_MAX_LINE;

/// Reply error codes ("#rig err <code> <text>").
enum class ErrorCode : int {
  kUnknownCommand = EVALKIT_ERR_UNKNOWN_COMMAND,
  kBadArgument = EVALKIT_ERR_BAD_ARGUMENT,
  kBusy = EVALKIT_ERR_BUSY,  ///< not allowed while streaming
  kSensorFault = EVALKIT_ERR_SENSOR_FAULT,
  kOverrun = EVALKIT_ERR_OVERRUN,  ///< output buffer overflowed; records were dropped
  kTiming = EVALKIT_ERR_TIMING,    ///< the schedule is faster than the physics and the kit allow
  kLineTooLong = EVALKIT_ERR_LINE_TOO_LONG,
};

struct Slot {
  int tx = 0, rx = 0;   ///< sensor ids
  uint32_t gap_us = 0;  ///< trigger-to-trigger time from the previous slot; 0: the minimum
  friend bool operator==(const Slot&, const Slot&) = default;
};

// --- host commands ------------------------------------------------------------------------
struct Hello {};
struct Configure {
  std::optional<int> odr_div;    ///< 2, 4 or 8
  std::optional<int> samples;    ///< samples the sensor records, 1..340
  std::optional<int> first;      ///< windowed readout: first sample sent
  std::optional<int> count;      ///< windowed readout: samples sent (0: all from first)
  std::optional<int> tx_cycles;  ///< burst length in transducer cycles
  std::optional<bool> pretrigger;
  friend bool operator==(const Configure&, const Configure&) = default;
};
struct Sequence {
  std::vector<Slot> slots;  ///< repeated while streaming
  friend bool operator==(const Sequence&, const Sequence&) = default;
};
struct Start {
  std::optional<uint32_t> count;      ///< sequence repetitions; none: until !stop
  std::optional<uint32_t> period_us;  ///< sequence period; none: as fast as allowed
  friend bool operator==(const Start&, const Start&) = default;
};
struct Once {};
struct Stop {};
struct Status {};
struct Timing {};
struct Mode {
  bool binary = false;
};

using Command = std::variant<Hello, Configure, Sequence, Start, Once, Stop, Status, Timing, Mode>;

struct EvalKitError {
  ErrorCode code;
  std::string reason;
};

/// Parses one host line (without its '\n'). The error names the offending token.
std::variant<Command, EvalKitError> parse_command(std::string_view line);
std::string format_command(const Command& c);  ///< without '\n'

// --- kit replies --------------------------------------------------------------------------
struct HelloReply {
  std::string firmware;
  std::vector<std::pair<int, uint32_t>> sensors;  ///< id, measured f_op [Hz]
};
struct OkReply {
  std::string what;  ///< the command word acknowledged: cfg, seq, start, stop, once, mode
};
struct ErrReply {
  ErrorCode code;
  std::string text;
};
struct StatusReply {
  bool running = false;
  uint32_t log_id = 0;
  uint64_t records = 0, overruns = 0;
  int odr_div = 2, samples = kRsMaxSamples, first = 0, count = 0;
  bool binary = false;
  std::string fault;  ///< empty when healthy, e.g. "no-echo:1"
};
struct TimingReply {
  uint32_t min_gap_us = 0;   ///< shortest trigger-to-trigger gap for the configured record
  uint32_t overhead_us = 0;  ///< kit overhead inside that gap
  uint32_t link_bytes_per_s = 0;
  uint32_t record_bytes = 0;  ///< bytes one record takes on the link in the current mode
};
struct DoneReply {
  uint64_t records = 0;  ///< "#rig done": a counted !start finished
};
using Reply = std::variant<HelloReply, OkReply, ErrReply, StatusReply, TimingReply, DoneReply>;

std::string format_reply(const Reply& r);  ///< one line without '\n', starting "#rig "
/// Parses a '#rig …' line (with or without the '#'); nullopt for other comment lines.
std::optional<Reply> parse_reply(std::string_view line);

// --- binary data frames -------------------------------------------------------------------
// 0xA5 0x5A | version u8 | type u8 | length u16 | payload[length] | crc16 u16
// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over version..payload. Little-endian.
inline constexpr uint8_t kFrameMagic0 = EVALKIT_FRAME_MAGIC0, kFrameMagic1 = EVALKIT_FRAME_MAGIC1;
inline constexpr uint8_t kFrameVersion = EVALKIT_FRAME_VERSION;
inline constexpr uint8_t kFrameRecord = EVALKIT_FRAME_RECORD;  ///< payload: BinaryRecord
inline constexpr std::size_t kMaxPayload = EVALKIT_RECORD_HEAD_BYTES + 4 * kRsMaxSamples;

/// A record in binary mode: exact µs time (no float32 loss) and only the windowed samples.
struct BinaryRecord {
  uint8_t log_id = 0;
  uint8_t slot = 0;
  uint8_t tx_id = 0, rx_id = 0;
  uint64_t time_us = 0;
  uint32_t range_q5 = 0xFFFFFFFF;  ///< one-way range in 1/32 mm; 0xFFFFFFFF: no target
  uint16_t amplitude = 0;
  uint16_t first = 0;  ///< index of iq[0] in the full record
  std::vector<IqSample> iq;
  friend bool operator==(const BinaryRecord&, const BinaryRecord&) = default;
};

uint16_t crc16_ccitt(const uint8_t* data, std::size_t n, uint16_t crc = 0xFFFF);
void encode_frame(std::string& out, const BinaryRecord& r);

/// Splits a kit output stream into text lines and binary frames; resynchronises on garbage.
class KitStreamDecoder {
 public:
  struct Line {
    std::string text;  ///< without the line end
  };
  struct Frame {
    BinaryRecord record;
  };
  struct Garbage {
    std::string reason;  ///< CRC mismatch, bad length, unknown version/type
  };
  using Item = std::variant<Line, Frame, Garbage>;

  void feed(std::string_view bytes);
  std::optional<Item> poll();

  uint64_t crc_errors() const { return crc_errors_; }
  uint64_t resyncs() const { return resyncs_; }

 private:
  void parse();
  bool skip_garbage(const uint8_t* b, std::size_t avail);
  bool take_frame(const uint8_t* b, std::size_t avail);
  bool take_line(const uint8_t* b, std::size_t avail);
  bool skip_long_line(const uint8_t* b, std::size_t avail);
  bool end_long_line(std::size_t consumed);
  std::string buf_;
  std::size_t pos_ = 0;
  std::vector<Item> out_;
  std::size_t out_pos_ = 0;
  std::size_t garbage_run_ = 0;  ///< garbage bytes skipped at the end of what arrived, not yet reported
  bool long_line_ = false;       ///< dropping a text line longer than 64 kB until its end
  uint64_t crc_errors_ = 0, resyncs_ = 0;
};

/// Red Swallow record from a binary one (time through the kit's float32 conversion, as text).
RsRecord to_rs_record(const BinaryRecord& b);

}  // namespace rig::protocols::evalkit
