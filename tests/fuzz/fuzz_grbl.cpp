// Grbl, both directions: the simulator's host-to-Grbl intake (bytes in any chunking, realtime
// bytes, comments, overlong lines, then the G-code word parser) and the driver's report parser
// (every line Grbl sends back: ok, error:n, ALARM:n, <status>, [messages], $n=v settings).
#include <string>
#include <variant>

#include "fuzz_support.hpp"
#include "protocols/grbl.hpp"

namespace g = rig::protocols::grbl;

namespace {

// Fed whole and fed in chunks, the intake yields the same items.
void intake(std::string_view in) {
  g::LineIntake whole, chunked;
  std::vector<g::LineIntake::Item> a, b;
  whole.feed(in, a);
  for (auto c : rig::fuzz::chunks(in)) chunked.feed(c, b);
  FUZZ_CHECK(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    FUZZ_CHECK(a[i].index() == b[i].index());
    if (const auto* l = std::get_if<g::LineIntake::Line>(&a[i])) {
      FUZZ_CHECK(l->text == std::get<g::LineIntake::Line>(b[i]).text);
      FUZZ_CHECK(l->overflow || l->text.size() <= 80);
      const auto words = g::parse_words(l->text);
      if (const auto* w = std::get_if<std::vector<g::Word>>(&words)) FUZZ_CHECK(w->size() <= l->text.size());
      if (const auto* code = std::get_if<int>(&words)) FUZZ_CHECK(*g::error_text(*code) != '\0');
    }
  }
}

// A status report that parses prints back to a line that parses to the same print.
void reports(std::string_view in) {
  for (auto line : rig::fuzz::lines(in)) {
    const g::Response r = g::classify(line);
    (void)r;
    if (const auto s = g::parse_status(line)) {
      const std::string printed = g::format_status(*s);
      const auto again = g::parse_status(printed);
      FUZZ_CHECK(again.has_value());
      FUZZ_CHECK(g::format_status(*again) == printed);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string_view in = rig::fuzz::as_view(data, size);
  intake(in);
  reports(in);
  return 0;
}
