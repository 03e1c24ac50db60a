#pragma once
// Grbl 1.1h serial protocol (protocols/docs/grbl-notes.md), sans-I/O, shared by rigd's stand
// driver and the simulator's stand:
//  * LineIntake: host bytes → lines and real-time commands exactly as Grbl's RX ISR and
//    protocol_main_loop split them (\r or \n ends a line, real-time bytes are pulled out anywhere,
//    spaces/comments dropped, letters upper-cased, > 79 kept characters → overflow).
//  * parse_words: a cleaned line → (letter, value) words, or the Grbl error code.
//  * Status: the '<…>' report, formatted and parsed (missing and reordered fields accepted).
//  * classify: one line from Grbl → what it is (ok, error:N, ALARM:N, [MSG:…], status, banner…).
//  * format_number: Grbl's printFloat (round half up on the magnitude, sign kept for −0.000).
// No I/O, no clocks; values, not exceptions.

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace rig::protocols::grbl {

inline constexpr std::string_view kBanner = "\r\nGrbl 1.1h ['$' for help]\r\n";
inline constexpr std::size_t kLineBuffer = 80;  ///< LINE_BUFFER_SIZE; 79 kept characters fit
inline constexpr int kPlannerBlocks = 15;       ///< usable blocks (BLOCK_BUFFER_SIZE − 1)
inline constexpr int kRxBuffer = 128;

namespace rt {
inline constexpr uint8_t kStatus = '?', kFeedHold = '!', kCycleStart = '~', kReset = 0x18;
inline constexpr uint8_t kSafetyDoor = 0x84, kJogCancel = 0x85;
}  // namespace rt
/// True for bytes Grbl takes out of the stream in its RX interrupt.
inline bool is_realtime(uint8_t b) {
  return b == '?' || b == '!' || b == '~' || b == 0x18 || b >= 0x80;
}

// Error and alarm codes used by batrig (doc/csv/error_codes_en_US.csv, alarm_codes_en_US.csv).
namespace err {
inline constexpr int kExpectedCommandLetter = 1, kBadNumberFormat = 2, kInvalidStatement = 3, kNegativeValue = 4,
                     kSettingDisabled = 5, kEepromReadFail = 7, kIdleError = 8, kSystemGcLock = 9, kSoftLimitError = 10,
                     kOverflow = 11, kTravelExceeded = 15, kInvalidJogCommand = 16, kUnsupportedCommand = 20,
                     kModalGroupViolation = 21, kUndefinedFeedRate = 22, kCommandValueNotInteger = 23,
                     kAxisCommandConflict = 24, kWordRepeated = 25, kNoAxisWords = 26, kValueWordMissing = 28,
                     kUnusedWords = 36;
}
namespace alarm {
inline constexpr int kHardLimit = 1, kSoftLimit = 2, kAbortCycle = 3, kHomingFailReset = 6, kHomingFailDoor = 7,
                     kHomingFailPulloff = 8, kHomingFailApproach = 9;
}
const char* error_text(int code);  ///< short English description, "" if unknown
const char* alarm_text(int code);

/// The `$n` settings (grbl-notes.md §6). Axis settings are base + axis (0 X, 1 Y, 2 Z).
namespace setting {
inline constexpr int kStatusMask = 10, kSoftLimits = 20, kHardLimits = 21, kHoming = 22;
inline constexpr int kStepsPerMm = 100, kMaxRate = 110, kAccel = 120, kTravel = 130;
}  // namespace setting
using Settings = std::map<int, double>;  ///< $n → value as `$$` prints it ($12x mm/s², $13x mm)
/// True for the numbers Grbl 1.1h knows (`$n=v` with any other n is error:3).
bool is_setting(int n);
/// The settings Grbl stores as integers (masks, flags, $26); the rest are floats.
bool is_integer_setting(int n);
/// Decimals `$$` prints: 0 for the integer settings and the RPM limits, 3 for the rest.
int setting_decimals(int n);
/// "$110" → "X max rate (mm/min)"; "" when unknown.
std::string setting_text(int n);
/// "$110=90000.000", as `$$` prints it.
std::string format_setting(int n, double v);
/// A setting whose value differs from what is wanted (absent: `have` empty).
struct SettingMismatch {
  int number;
  std::optional<double> have;
  double want;
};
/// The wanted settings that `have` lacks or holds another value for, at the precision `$$`
/// prints (half a unit of its last digit), in setting order.
std::vector<SettingMismatch> compare_settings(const Settings& have, const Settings& want);
/// "$110=500.000 (X max rate (mm/min); wanted 90000.000)", or "$110 missing (…; wanted …)".
std::string describe(const SettingMismatch& m);

/// Host → Grbl byte splitter.
class LineIntake {
 public:
  struct Line {
    std::string text;       ///< cleaned: no spaces/comments, upper-case
    bool overflow = false;  ///< more than 79 kept characters: Grbl replies error:11
  };
  struct Realtime {
    uint8_t byte;
  };
  using Item = std::variant<Line, Realtime>;

  /// Appends the items the bytes complete to `out`, in arrival order.
  void feed(std::string_view bytes, std::vector<Item>& out);
  /// Soft reset flushes the RX buffer: a partial line is discarded.
  void reset();

 private:
  std::string line_;
  bool overflow_ = false, in_paren_ = false, in_semicolon_ = false;
};

struct Word {
  char letter;
  double value;
  bool has_fraction;  ///< a '.' with digits after it appeared (G1.5 vs G1)
};
/// Splits a cleaned line into words; on failure the Grbl error code (1 or 2).
std::variant<std::vector<Word>, int> parse_words(std::string_view cleaned);

/// printFloat(n, decimals).
std::string format_number(double v, int decimals);

struct Status {
  std::string state = "Idle";                 ///< Idle, Run, Hold, Jog, Alarm, Door, Check, Home, Sleep
  int substate = -1;                          ///< Hold:0/1, Door:0..3; −1 when absent
  std::array<double, 3> pos{};                ///< MPos or WPos
  bool machine = true;                        ///< MPos (true) or WPos
  std::optional<std::pair<int, int>> buffer;  ///< Bf: planner blocks free, RX bytes free
  double feed = 0, spindle = 0;
  std::optional<std::array<double, 3>> wco;
  std::optional<std::array<int, 3>> overrides;
  std::string pins;  ///< Pn: letters, empty when none
  bool inches = false;
};
/// Formats a report in Grbl's field order (without the line end).
std::string format_status(const Status& s);
/// Parses '<…>' (with or without line end); accepts missing or reordered fields after the first.
std::optional<Status> parse_status(std::string_view line);

/// One line from Grbl, classified for a driver.
struct Ok {};
struct Error {
  int code;
};
struct Alarm {
  int code;
};
struct Message {
  std::string text;  ///< inside [MSG:…]
};
/// The message of Grbl's critical-event loop (after ALARM:1/2): only a reset is served, and a
/// reset received before it was printed has been discarded.
inline constexpr std::string_view kResetToContinue = "Reset to continue";
struct Feedback {
  std::string kind, text;  ///< [GC:…], [VER:…], [OPT:…], [HLP:…], [G54:…], [PRB:…], [echo:…]
};
struct Setting {
  int number;
  std::string value;
};
struct Banner {
  std::string version;  ///< "1.1h"
};
struct StartupLine {
  std::string text;  ///< '>…:ok' / '>…:error:N'
};
struct Unknown {
  std::string text;
};
using Response = std::variant<Ok, Error, Alarm, Message, Feedback, Setting, Status, Banner, StartupLine, Unknown>;
/// Classifies one line (without its line end; empty lines are Unknown{""}).
Response classify(std::string_view line);

}  // namespace rig::protocols::grbl
