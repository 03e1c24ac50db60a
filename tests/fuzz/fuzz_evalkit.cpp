// The eval kit's wire: host commands as the kit firmware (rig-sim) parses them, its "#rig"
// replies as the driver parses them, and its output stream of text lines and CRC-framed binary
// records (garbage, torn frames, bad CRCs), in any chunking.
#include <string>
#include <variant>

#include "fuzz_support.hpp"
#include "protocols/evalkit.hpp"

extern "C" {
#include "kit_internal.h"  // the kit firmware's parser (firmware_stub/evalkit, C)
}

namespace k = rig::protocols::evalkit;

namespace {

// The kit firmware refuses a line exactly as the codec does, with the same code and words, and
// accepts what it accepts. Both see the line as the firmware's UART does: '\r' dropped.
void same_as_firmware(std::string_view line) {
  std::string seen;
  for (char c : line)
    if (c != '\r') seen += c;
  if (seen.empty() || seen.find('\0') != std::string::npos) return;  // the firmware prints C strings
  const auto ref = k::parse_command(seen);
  static kit_cmd_t fw;
  kit_parse(seen.data(), seen.size(), &fw);
  if (const auto* e = std::get_if<k::EvalKitError>(&ref)) {
    FUZZ_CHECK(fw.kind == KIT_CMD_ERROR);
    FUZZ_CHECK(fw.err_code == static_cast<int>(e->code));
    FUZZ_CHECK(fw.err == e->reason);
  } else {
    FUZZ_CHECK(fw.kind != KIT_CMD_ERROR);
  }
}

// A command or reply that parses prints to a line that parses to the same print.
void lines(std::string_view in) {
  for (auto line : rig::fuzz::lines(in)) {
    const auto cmd = k::parse_command(line);
    same_as_firmware(line);
    if (const auto* c = std::get_if<k::Command>(&cmd)) {
      const std::string printed = k::format_command(*c);
      const auto again = k::parse_command(printed);
      FUZZ_CHECK(std::holds_alternative<k::Command>(again));
      FUZZ_CHECK(k::format_command(std::get<k::Command>(again)) == printed);
    } else {
      FUZZ_CHECK(!std::get<k::EvalKitError>(cmd).reason.empty());
    }
    if (const auto r = k::parse_reply(line)) {
      const std::string printed = k::format_reply(*r);
      const auto again = k::parse_reply(printed);
      FUZZ_CHECK(again.has_value());
      FUZZ_CHECK(k::format_reply(*again) == printed);
    }
  }
}

std::vector<k::KitStreamDecoder::Item> drain(k::KitStreamDecoder& d) {
  std::vector<k::KitStreamDecoder::Item> out;
  while (auto i = d.poll()) out.push_back(std::move(*i));
  return out;
}

// The same items whole or chunked; a decoded record re-encodes to a frame that decodes to it.
void stream(std::string_view in) {
  k::KitStreamDecoder whole, chunked;
  whole.feed(in);
  const auto a = drain(whole);
  std::vector<k::KitStreamDecoder::Item> b;
  for (auto c : rig::fuzz::chunks(in)) {
    chunked.feed(c);
    for (auto& i : drain(chunked)) b.push_back(std::move(i));
  }
  FUZZ_CHECK(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    FUZZ_CHECK(a[i].index() == b[i].index());
    if (const auto* f = std::get_if<k::KitStreamDecoder::Frame>(&a[i])) {
      FUZZ_CHECK(f->record == std::get<k::KitStreamDecoder::Frame>(b[i]).record);
      FUZZ_CHECK(f->record.iq.size() <= static_cast<std::size_t>(rig::protocols::kRsMaxSamples));
      std::string frame;
      k::encode_frame(frame, f->record);
      k::KitStreamDecoder again;
      again.feed(frame);
      const auto r = drain(again);
      FUZZ_CHECK(r.size() == 1 && std::holds_alternative<k::KitStreamDecoder::Frame>(r[0]));
      FUZZ_CHECK(std::get<k::KitStreamDecoder::Frame>(r[0]).record == f->record);
      (void)k::to_rs_record(f->record);
    }
    if (const auto* l = std::get_if<k::KitStreamDecoder::Line>(&a[i]))
      FUZZ_CHECK(l->text == std::get<k::KitStreamDecoder::Line>(b[i]).text);
  }
  FUZZ_CHECK(whole.crc_errors() == chunked.crc_errors());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string_view in = rig::fuzz::as_view(data, size);
  lines(in);
  stream(in);
  return 0;
}
