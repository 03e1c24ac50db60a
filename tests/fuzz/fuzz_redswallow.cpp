// Red Swallow logs (SonicLib's ch_log text, both dialects, IQ and amplitude content) as rigd
// reads them from the eval kit and from files: the same events however the bytes arrive, counts
// that agree with the events, and a record written back under the parsed header that parses (if
// that header admits it) to a record which writes the same.
#include <string>
#include <variant>

#include "fuzz_support.hpp"
#include "protocols/redswallow.hpp"

namespace p = rig::protocols;

namespace {

std::vector<p::RsEvent> drain(p::RedSwallowParser& r) {
  std::vector<p::RsEvent> out;
  while (auto e = r.poll()) out.push_back(std::move(*e));
  return out;
}

void rewrite(const p::RsHeader& header, const p::RsRecord& rec) {
  std::string once;
  p::rs_write_header(once, header);
  const std::size_t header_end = once.size();
  p::rs_write_record(once, rec, header.dialect, header.content);
  p::RedSwallowParser again;
  again.feed(once);
  again.finish();
  const p::RsRecord* got = nullptr;
  std::vector<p::RsEvent> ev = drain(again);
  for (const auto& e : ev)
    if (const auto* r = std::get_if<p::RsRecord>(&e)) got = r;
  // The final header may not be the one the record was read under (a later header line changed
  // it): a record it does not admit proves nothing.
  if (!got) return;
  std::string twice;
  p::rs_write_record(twice, *got, header.dialect, header.content);
  FUZZ_CHECK(once.substr(header_end) == twice);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string_view in = rig::fuzz::as_view(data, size);
  p::RedSwallowParser whole, chunked;
  whole.feed(in);
  whole.finish();
  const auto a = drain(whole);
  std::vector<p::RsEvent> b;
  for (auto c : rig::fuzz::chunks(in)) {
    chunked.feed(c);
    for (auto& e : drain(chunked)) b.push_back(std::move(e));
  }
  chunked.finish();
  for (auto& e : drain(chunked)) b.push_back(std::move(e));
  FUZZ_CHECK(a.size() == b.size());
  std::size_t records = 0, errors = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    FUZZ_CHECK(a[i].index() == b[i].index());
    if (const auto* r = std::get_if<p::RsRecord>(&a[i])) {
      FUZZ_CHECK(*r == std::get<p::RsRecord>(b[i]));
      FUZZ_CHECK(r->iq.size() <= static_cast<std::size_t>(p::kRsMaxSamples));
      ++records;
      if (records <= 4) rewrite(whole.header(), *r);
    }
    if (const auto* e = std::get_if<p::RsError>(&a[i])) {
      FUZZ_CHECK(!e->reason.empty());
      ++errors;
    }
  }
  FUZZ_CHECK(whole.stats().records == records && whole.stats().errors == errors);
  FUZZ_CHECK(whole.header() == chunked.header());
  return 0;
}
