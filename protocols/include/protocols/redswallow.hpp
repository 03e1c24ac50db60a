#pragma once
// TDK/Chirp "Red Swallow" log: the text format that SonicLib's ch_log_init()/ch_log_append()
// print on the eval kit's console (docs/protocols.md §3.2). Sans-I/O: no files, sockets or clocks.
//
//   # TDK InvenSense Embedded Redswallow Log            (older: "# Chirp Microsystems ...")
//   # sample rate: 100.00 S/s
//   # Decimation factor: 1
//   # Content: iq                                        (or amp)
//   # Sensors ID: 0                                      ┐
//   # Sensors FOP: 175000 Hz                             │ once per sensor
//   # Sensors NB Samples: 340                            │
//   # Sensors NB First samples skipped: 0                │
//   # header, log ID, time [s], ..., idata_<cm>..., qdata_<cm>...   ┘ (older: after each sensor)
//   chlog, <log_id>, <t %0.6f>, <tx>, <rx>, <range_cm %0.1f>, <amp>, <detected>, <annot>, I..., Q...
//
// In a chlog line all I values come first, then all Q values; in memory batrig keeps SonicLib's
// Q-first sample struct. Lines end in "\r\n" (TDK) or "\n" (Chirp); the parser accepts both and
// reassembles lines split across arbitrary read boundaries.
//
// Threading: a parser or writer is a plain value; use each from one thread at a time.
// Errors: malformed lines never throw; they produce an RsError event (1-based line number and a
// reason) and parsing continues with the next line, so good lines around a bad one are kept.

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace rig::protocols {

/// One IQ sample, Q first, as SonicLib's ch_iq_sample_t. Units: LSB.
struct IqSample {
  int16_t q = 0;
  int16_t i = 0;
  friend bool operator==(const IqSample&, const IqSample&) = default;
};

enum class RsContent { kIq, kAmp };
enum class RsDialect { kTdk, kChirp };  ///< TDK: CRLF, column line per sensor. Chirp: LF.

/// The no-target range printed by ch_log_append: CH_NO_TARGET (0xFFFFFFFF) / 320, in cm.
inline constexpr double kRsNoTargetRangeCm = 4294967295.0 / 320.0;

struct RsSensorInfo {
  int id = 0;
  uint32_t fop_hz = 0;           ///< operating frequency as the kit measured it
  int nb_samples = 0;            ///< samples per record before log decimation
  int first_skipped = 0;         ///< "NB First samples skipped"
  std::vector<double> range_cm;  ///< column labels idata_<cm> (one per logged sample)
  friend bool operator==(const RsSensorInfo&, const RsSensorInfo&) = default;
};

struct RsHeader {
  RsDialect dialect = RsDialect::kTdk;
  std::optional<double> sample_rate_sps;  ///< nullopt when the kit printed "inf" (interval 0)
  int decimation = 1;
  RsContent content = RsContent::kIq;
  std::vector<RsSensorInfo> sensors;
  const RsSensorInfo* sensor(int id) const;
  friend bool operator==(const RsHeader&, const RsHeader&) = default;
};

/// One measurement as seen by one receiver.
struct RsRecord {
  uint32_t log_id = 0;
  double time_s = 0;  ///< kit timer at the measurement, through SonicLib's float32 conversion
  int tx_id = 0;
  int rx_id = 0;
  double range_cm = kRsNoTargetRangeCm;  ///< one-way range; kRsNoTargetRangeCm when none
  uint32_t amplitude = 0;
  bool detected = false;
  uint32_t annotation = 0;   ///< batrig kits: slot index within the pulse schedule
  std::vector<IqSample> iq;  ///< in amp content: q = 0, i = amplitude
  friend bool operator==(const RsRecord&, const RsRecord&) = default;
};

struct RsError {
  std::size_t line = 0;  ///< 1-based line number in the stream
  std::string reason;
};

/// A header field changed (the parser's header() holds the whole header so far).
struct RsHeaderUpdate {};
/// A '#' line that is not a header field, e.g. a batrig kit reply "#rig ok start".
struct RsComment {
  std::string text;  ///< without the leading '#' and one following space
};
/// A line that is neither '#' nor chlog (the kit's start banner, version lines): not an error.
struct RsText {
  std::string text;
};

using RsEvent = std::variant<RsRecord, RsHeaderUpdate, RsComment, RsText, RsError>;

struct RsParserStats {
  std::size_t lines = 0;
  std::size_t records = 0;
  std::size_t errors = 0;
  std::size_t overlong_lines = 0;
};

/// Incremental parser: feed() bytes in any chunking, then drain events with poll().
class RedSwallowParser {
 public:
  /// Lines longer than this are dropped with an error (a 340-sample IQ line is about 4.5 kB).
  static constexpr std::size_t kMaxLine = 64 * 1024;

  void feed(std::string_view bytes);
  /// End of stream: a final line without a line end is parsed too.
  void finish();
  std::optional<RsEvent> poll();

  const RsHeader& header() const { return header_; }
  const RsParserStats& stats() const { return stats_; }

 private:
  void parse_line(std::string_view line);
  void parse_hash_line(std::string_view body);
  void parse_chlog(std::string_view line);
  void error(std::string reason);

  std::string partial_;
  bool discarding_ = false;  // inside an overlong line, until its line end
  RsHeader header_;
  bool banner_seen_ = false;
  std::deque<RsEvent> events_;
  RsParserStats stats_;
};

/// The speed of sound SonicLib assumes when it turns sample indices into ranges [m/s].
inline constexpr double kRsSoundSpeedMps = 343.0;
/// The most IQ samples one ICU-x0201 record holds.
inline constexpr int kRsMaxSamples = 340;
inline constexpr double kRsNominalFopHz = 175000.0;  ///< ICU-10201 nominal f_op; IQ rate f_s = f_op / odr

/// The range the last of `n_samples` samples stands for, as the kit labels its columns:
/// n·c/(f_op/odr)/2 in mm (half the round trip at SonicLib's speed of sound).
inline double rs_max_range_mm(int n_samples, double fop_hz, double odr_div) {
  return n_samples * kRsSoundSpeedMps / (fop_hz / odr_div) / 2.0 * 1000.0;
}

/// Column labels for a sensor, as ch_log_init prints them: max_range·(k+1)/(N·10) cm.
std::vector<double> rs_range_labels(double max_range_mm, int nb_samples, int first_skipped, int decimation);

/// The kit's timestamp as ch_log_append computes it: µs → float32 → /1e6 (resolution degrades
/// with uptime: ≈ 64 µs after 17 min).
double rs_kit_time_s(uint64_t timestamp_us);

/// Writer. Appends to `out` so a caller can reuse one buffer per record.
void rs_write_header(std::string& out, const RsHeader& header);
/// In amp content the I slots print as unsigned amplitudes and the Q slots as 0.
void rs_write_record(std::string& out, const RsRecord& record, RsDialect dialect = RsDialect::kTdk,
                     RsContent content = RsContent::kIq);

}  // namespace rig::protocols
