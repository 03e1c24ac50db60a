// CRTP and CPX: a CRTP packet from a datagram (the UDP link), its generic setpoint, TOC item
// and log data payloads (what the simulated firmware and the driver decode), log and parameter
// values of every type, and the CPX-over-UART framing (the serial link) in any chunking.
#include <cmath>
#include <cstring>
#include <string>

#include "fuzz_support.hpp"
#include "protocols/crtp.hpp"

namespace c = rig::protocols::crtp;

namespace {

void packet(std::string_view in) {
  const auto p = c::parse(in);
  FUZZ_CHECK(p.has_value() == (!in.empty() && in.size() <= 31));
  if (!p) return;
  FUZZ_CHECK(p->data.size() <= 30);
  FUZZ_CHECK(c::parse(p->bytes()) == p);  // what we send of it is what we parsed
  if (const auto s = c::decode_generic_setpoint(p->data)) (void)s->stop();
  if (!p->data.empty() && p->data[0] == 0x02) {
    if (const auto t = c::decode_toc_item(p->data)) {
      const auto again = c::decode_toc_item(c::encode_toc_item(*t));
      FUZZ_CHECK(again && again->id == t->id && again->type == t->type && again->group == t->group &&
                 again->name == t->name);
    }
  }
  if (const auto d = c::decode_log_data(p->data)) {
    FUZZ_CHECK(d->timestamp_ms < (1u << 24));
    const auto again = c::decode_log_data(c::encode_log_data(*d));
    FUZZ_CHECK(again && again->block == d->block && again->timestamp_ms == d->timestamp_ms &&
               again->values == d->values);
  }
}

// Every type byte against the input's bytes: a value that unpacks packs back to bytes that
// unpack to the same value (NaN stays NaN).
void values(std::string_view in) {
  if (in.empty()) return;
  const auto type = static_cast<uint8_t>(in[0]);
  const std::string_view bytes = in.substr(1);
  auto same = [](double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; };
  if (const auto v = c::unpack_log_value(bytes, type)) {
    std::string out;
    c::pack_log_value(out, type, *v);
    FUZZ_CHECK(static_cast<int>(out.size()) == c::log_size(type));
    const auto again = c::unpack_log_value(out, type);
    // The firmware's fp16 has no subnormals: below 2^-14 it flushes or mangles (as it does).
    const bool lossy = (type & 0x0F) == c::ltype::kFp16 && std::abs(*v) < std::ldexp(1.0, -14);
    FUZZ_CHECK(again && (lossy || same(*again, *v)));
  }
  if (const auto v = c::unpack_param_value(bytes, type)) {
    std::string out;
    c::pack_param_value(out, type, *v);
    FUZZ_CHECK(static_cast<int>(out.size()) == c::param_size(type));
    const auto again = c::unpack_param_value(out, type);
    const bool lossy = (type & 0x07) == 0x05 && std::abs(*v) < std::ldexp(1.0, -14);  // FP16, as above
    FUZZ_CHECK(again && (lossy || same(*again, *v)));
  }
}

// The UART receiver gives the same frames however the bytes arrive, and a frame re-encoded
// decodes to itself.
void cpx_stream(std::string_view in) {
  c::cpx::Decoder whole, chunked;
  whole.feed(in);
  for (auto ch : rig::fuzz::chunks(in)) chunked.feed(ch);
  for (;;) {
    const auto a = whole.poll();
    const auto b = chunked.poll();
    FUZZ_CHECK(a.has_value() == b.has_value());
    if (!a) break;
    FUZZ_CHECK(a->cts == b->cts && a->message.data == b->message.data);
    if (a->cts) continue;
    FUZZ_CHECK(a->message.data.size() + 2 <= c::cpx::kMaxWire);
    c::cpx::Decoder again;
    again.feed(c::cpx::encode(a->message));
    const auto r = again.poll();
    FUZZ_CHECK(r && !r->cts && r->message.data == a->message.data && r->message.source == a->message.source &&
               r->message.destination == a->message.destination && r->message.function == a->message.function &&
               r->message.last == a->message.last);
  }
  FUZZ_CHECK(whole.checksum_errors() == chunked.checksum_errors());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string_view in = rig::fuzz::as_view(data, size);
  packet(in);
  values(in);
  cpx_stream(in);
  return 0;
}
