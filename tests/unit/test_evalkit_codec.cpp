// batrig eval-kit protocol v1: golden vectors (commands, errors, replies, a binary frame), frame
// decoding with resynchronisation after garbage and CRC damage.
#include <catch2/catch.hpp>

#include <fstream>

#include "evalkit_vectors.hpp"
#include "protocols/evalkit.hpp"

using namespace rig::protocols;
namespace ek = rig::protocols::evalkit;

namespace {
std::string unhex(const std::string& h) {
  std::string out;
  for (std::size_t i = 0; i + 1 < h.size(); i += 2) out += static_cast<char>(std::stoi(h.substr(i, 2), nullptr, 16));
  return out;
}
// The decoder's items for `stream` fed `chunk` bytes at a time, one line of text, and its resync count.
std::pair<std::string, uint64_t> items_of(const std::string& stream, std::size_t chunk) {
  ek::KitStreamDecoder d;
  std::string out;
  for (std::size_t i = 0; i < stream.size(); i += chunk) {
    d.feed(stream.substr(i, chunk));
    while (auto it = d.poll()) {
      if (const auto* l = std::get_if<ek::KitStreamDecoder::Line>(&*it)) out += "line '" + l->text + "'; ";
      if (const auto* g = std::get_if<ek::KitStreamDecoder::Garbage>(&*it)) out += "garbage " + g->reason + "; ";
      if (std::holds_alternative<ek::KitStreamDecoder::Frame>(*it)) out += "frame; ";
    }
  }
  return {out, d.resyncs()};
}
}  // namespace

TEST_CASE("eval-kit golden vectors round-trip and bad lines name their error") {
  int n = 0;
  for (const auto& [kind, text] : rig::test::evalkit_vectors()) {
    INFO(kind << " " << text);
    if (kind == "cmd") {
      const auto r = ek::parse_command(text);
      REQUIRE(std::holds_alternative<ek::Command>(r));
      CHECK(ek::format_command(std::get<ek::Command>(r)) == text);
    } else if (kind == "bad") {
      const auto sp = text.find(' ');
      const auto r = ek::parse_command(text.substr(sp + 1));
      REQUIRE(std::holds_alternative<ek::EvalKitError>(r));
      CHECK(static_cast<int>(std::get<ek::EvalKitError>(r).code) == std::stoi(text.substr(0, sp)));
      CHECK_FALSE(std::get<ek::EvalKitError>(r).reason.empty());
    } else if (kind == "reply") {
      const auto r = ek::parse_reply(text);
      REQUIRE(r);
      CHECK(ek::format_reply(*r) == text);
    } else if (kind == "frame") {
      ek::KitStreamDecoder d;
      d.feed(unhex(text));
      const auto it = d.poll();
      REQUIRE(it);
      const auto& f = std::get<ek::KitStreamDecoder::Frame>(*it).record;
      CHECK(f.log_id == 3);
      CHECK(f.rx_id == 1);
      CHECK(f.time_us == 12345678u);
      CHECK(f.range_q5 == 18000u);
      CHECK(f.first == 250);
      REQUIRE(f.iq.size() == 2);
      CHECK(f.iq[0] == IqSample{100, -200});
      std::string again;
      ek::encode_frame(again, f);
      CHECK(again == unhex(text));
      const RsRecord rs = ek::to_rs_record(f);
      CHECK(rs.range_cm == Approx(56.25));
      CHECK(rs.time_s == Approx(12.345678).margin(1e-6));
    }
    ++n;
  }
  CHECK(n >= 29);
}

TEST_CASE("the stream decoder separates lines and frames and resynchronises after damage") {
  ek::BinaryRecord r;
  r.log_id = 1;
  r.tx_id = 0;
  r.rx_id = 1;
  r.time_us = 42;
  r.iq = {{1, 2}, {3, 4}, {5, 6}};
  std::string good;
  ek::encode_frame(good, r);
  std::string bad = good;
  bad[10] ^= 0x40;  // payload bit flip: CRC mismatch
  const std::string stream =
      "#rig ok start\r\n" + good + std::string("\x01\x02\xff garbage\r\n") + bad + good + "chlog, 1, 0.1\r\n";
  for (std::size_t chunk : {1u, 3u, 7u, 1000u}) {
    ek::KitStreamDecoder d;
    std::vector<ek::KitStreamDecoder::Item> items;
    for (std::size_t i = 0; i < stream.size(); i += chunk) {
      d.feed(stream.substr(i, chunk));
      while (auto it = d.poll()) items.push_back(std::move(*it));
    }
    int frames = 0, lines = 0, garbage = 0;
    for (const auto& it : items) {
      frames += std::holds_alternative<ek::KitStreamDecoder::Frame>(it);
      lines += std::holds_alternative<ek::KitStreamDecoder::Line>(it);
      garbage += std::holds_alternative<ek::KitStreamDecoder::Garbage>(it);
    }
    INFO("chunk " << chunk);
    CHECK(frames == 2);
    CHECK(d.crc_errors() == 1);
    CHECK(garbage >= 2);
    CHECK(lines >= 2);
    CHECK(std::get<ek::KitStreamDecoder::Line>(items.front()).text == "#rig ok start");
  }
}

TEST_CASE("the stream decoder's items do not depend on how the bytes arrive and a torn line keeps the frame after it") {
  ek::BinaryRecord r;
  r.log_id = 2;
  r.rx_id = 1;
  r.iq = {{7, 8}};
  std::string frame;
  ek::encode_frame(frame, r);
  // A line torn by a kit reset runs into a frame; a garbage run spans the chunk boundaries.
  const std::string stream = "#rig ok st" + frame + std::string(40, '\x01') + "\n#rig done 1\n";
  auto describe = [&](std::size_t chunk) { return items_of(stream, chunk).first; };
  const std::string whole = describe(stream.size());
  CHECK(whole ==
        "garbage text line torn by a frame: 10 byte(s) dropped; frame; garbage 40 byte(s) of garbage skipped; "
        "line ''; line '#rig done 1'; ");
  for (std::size_t chunk : {1u, 2u, 5u, 13u}) {
    INFO("chunk " << chunk);
    CHECK(describe(chunk) == whole);
  }
}

TEST_CASE("a text line over 64 kB is one garbage item however it arrives, and a frame after it is kept") {
  ek::BinaryRecord r;
  r.iq = {{1, 2}};
  std::string frame;
  ek::encode_frame(frame, r);
  // Ended by its newline, then torn by a frame: before, a line fed in pieces lost its start and
  // its tail came out as a line of its own (it could have read as a reply).
  const std::string stream =
      std::string(70000, 'x') + "\n#rig ok\n" + std::string(66000, 'y') + frame + "#rig done 1\n";
  auto describe = [&](std::size_t chunk) {
    const auto [items, resyncs] = items_of(stream, chunk);
    CHECK(resyncs == 2);
    return items;
  };
  const std::string whole = describe(stream.size());
  CHECK(whole ==
        "garbage text line longer than 64 kB: dropped; line '#rig ok'; garbage text line longer than 64 kB: dropped; "
        "frame; line '#rig done 1'; ");
  for (std::size_t chunk : {7u, 1000u, 4096u, 65536u, 65537u}) {
    INFO("chunk " << chunk);
    CHECK(describe(chunk) == whole);
  }
}

TEST_CASE("a status reply's field that is not a whole number in range reads 0") {
  const auto r = ek::parse_reply("#rig status state=run log_id=3 first=125666666666666666x count=4294967296 odr=4");
  REQUIRE(r);
  const auto& s = std::get<ek::StatusReply>(*r);
  CHECK(s.first == 0);  // not the prefix's value cast to int
  CHECK(s.count == 0);  // beyond int
  CHECK(s.odr_div == 4);
  CHECK(s.log_id == 3);
}
