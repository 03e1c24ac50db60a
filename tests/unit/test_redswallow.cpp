// Red Swallow codec: golden vectors (decode, re-encode byte for byte), arbitrary chunking,
// malformed input, the kit's float32 timestamps.
#include <catch2/catch.hpp>

#include <fstream>
#include <random>
#include <sstream>

#include "protocols/redswallow.hpp"

using namespace rig::protocols;

namespace {

std::string slurp(const std::string& name) {
  std::ifstream in(std::string(RIG_SOURCE_DIR) + "/protocols/vectors/" + name, std::ios::binary);
  REQUIRE(in);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Parsed {
  RsHeader header;
  std::vector<RsRecord> records;
  std::vector<RsError> errors;
  std::vector<std::string> comments, texts;
};

Parsed parse_chunks(const std::string& data, const std::vector<std::size_t>& cuts) {
  RedSwallowParser p;
  Parsed out;
  std::size_t pos = 0;
  auto drain = [&] {
    while (auto e = p.poll()) {
      if (auto* r = std::get_if<RsRecord>(&*e)) out.records.push_back(*r);
      if (auto* x = std::get_if<RsError>(&*e)) out.errors.push_back(*x);
      if (auto* c = std::get_if<RsComment>(&*e)) out.comments.push_back(c->text);
      if (auto* t = std::get_if<RsText>(&*e)) out.texts.push_back(t->text);
    }
  };
  for (std::size_t c : cuts) {
    p.feed(std::string_view(data).substr(pos, c - pos));
    drain();
    pos = c;
  }
  p.feed(std::string_view(data).substr(pos));
  p.finish();
  drain();
  out.header = p.header();
  return out;
}

Parsed parse_all(const std::string& data) {
  return parse_chunks(data, {});
}

std::string reencode(const Parsed& p) {
  std::string s;
  rs_write_header(s, p.header);
  for (const auto& r : p.records) rs_write_record(s, r, p.header.dialect, p.header.content);
  return s;
}

}  // namespace

TEST_CASE("TDK golden vector decodes to the documented fields") {
  const Parsed p = parse_all(slurp("redswallow_tdk.rslog"));
  REQUIRE(p.errors.empty());
  CHECK(p.header.dialect == RsDialect::kTdk);
  CHECK(*p.header.sample_rate_sps == Approx(10.0));
  CHECK(p.header.content == RsContent::kIq);
  REQUIRE(p.header.sensors.size() == 2);
  CHECK(p.header.sensors[1].id == 1);
  CHECK(p.header.sensors[1].fop_hz == 176250u);
  CHECK(p.header.sensors[0].nb_samples == 8);
  CHECK(p.header.sensors[0].range_cm.size() == 8);
  CHECK(p.header.sensors[0].range_cm.back() == Approx(1.6));
  REQUIRE(p.records.size() == 4);
  const RsRecord& ab = p.records[0];
  CHECK(ab.tx_id == 0);
  CHECK(ab.rx_id == 1);
  CHECK(ab.range_cm == Approx(56.2));
  CHECK(ab.amplitude == 3021u);
  CHECK(ab.detected);
  // All I values first, then all Q values; in memory Q first per sample.
  CHECK(ab.iq[0] == IqSample{15, 120});
  CHECK(ab.iq[7] == IqSample{32767, -32768});
  CHECK(p.records[1].annotation == 1u);
  CHECK_FALSE(p.records[2].detected);
  CHECK(p.records[2].range_cm == Approx(kRsNoTargetRangeCm).epsilon(1e-9));
  CHECK(p.records[3].tx_id == p.records[3].rx_id);  // pulse-echo
}

TEST_CASE("golden vectors re-encode byte for byte") {
  for (const char* name : {"redswallow_tdk.rslog", "redswallow_chirp_amp.rslog"}) {
    INFO(name);
    const std::string raw = slurp(name);
    const Parsed p = parse_all(raw);
    REQUIRE(p.errors.empty());
    CHECK(reencode(p) == raw);
  }
}

TEST_CASE("Chirp dialect, amplitude content and an infinite sample rate") {
  const Parsed p = parse_all(slurp("redswallow_chirp_amp.rslog"));
  CHECK(p.header.dialect == RsDialect::kChirp);
  CHECK_FALSE(p.header.sample_rate_sps.has_value());
  CHECK(p.header.content == RsContent::kAmp);
  REQUIRE(p.records.size() == 2);
  CHECK(static_cast<uint16_t>(p.records[0].iq[0].i) == 65535);
  CHECK(p.records[0].iq[0].q == 0);
}

TEST_CASE("any chunking of the stream gives the same records") {
  const std::string raw = slurp("redswallow_tdk.rslog");
  const Parsed whole = parse_all(raw);
  for (std::size_t step : {1u, 2u, 3u, 7u, 64u, 333u}) {
    std::vector<std::size_t> cuts;
    for (std::size_t c = step; c < raw.size(); c += step) cuts.push_back(c);
    const Parsed p = parse_chunks(raw, cuts);
    INFO("chunk size " << step);
    CHECK(p.records == whole.records);
    CHECK(p.header == whole.header);
  }
  std::mt19937 rng(42);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<std::size_t> cuts;
    for (std::size_t c = 0; c < raw.size();) {
      c += 1 + rng() % 200;
      if (c < raw.size()) cuts.push_back(c);
    }
    CHECK(parse_chunks(raw, cuts).records == whole.records);
  }
}

TEST_CASE("LF-only and CRLF line ends are both accepted") {
  std::string raw = slurp("redswallow_tdk.rslog");
  std::string lf;
  for (char c : raw)
    if (c != '\r') lf += c;
  CHECK(parse_all(lf).records == parse_all(raw).records);
}

TEST_CASE("malformed lines give an error with line number and reason, good lines are kept") {
  std::string raw = slurp("redswallow_tdk.rslog");
  const auto first_chlog = raw.find("chlog");
  std::string bad = raw.substr(0, first_chlog);
  const std::string good = "chlog, 1, 0.5, 0, 1, 56.2, 3021, 1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 1, 2, 3, 4, 5, 6, 7, 8\r\n";
  bad += good;                                                                 // line 15
  bad += "chlog, 1, 0.6, 0, 1, 56.2, 3021, 1, 0, 1, 2, 3\r\n";                 // 16: odd count
  bad += "chlog, 1, 0.7, 0, x, 56.2, 3021, 1, 0\r\n";                          // 17: bad rx_id
  bad += "chlog, 1, 0.8, 0, 1, 56.2, 3021, 1, 0, 1, 2, 3, 4, 1, 2, 3, 4\r\n";  // 18: 4 != 8
  bad += "chlog, 1, 0.9, 0, 1, 56.2, 3021, 1, 0, 1, 2, 3, 4, 5, 6, 7, 40000, 1, 2, 3, 4, 5, 6, 7, 8\r\n";  // 19
  bad += std::string("ch\x01\x02log garbage\r\n");  // 20: control bytes
  bad += "chlog, 1\r\n";                            // 21: too short
  bad += "# Sensors FOP: fast Hz\r\n";              // 22: bad header
  bad += good;                                      // 23
  const Parsed p = parse_all(bad);
  REQUIRE(p.records.size() == 2);
  CHECK(p.records[0].time_s == Approx(0.5));
  REQUIRE(p.errors.size() == 7);
  CHECK(p.errors[0].line == 16);
  CHECK_THAT(p.errors[0].reason, Catch::Contains("odd number"));
  CHECK(p.errors[1].line == 17);
  CHECK_THAT(p.errors[1].reason, Catch::Contains("rx_id"));
  CHECK(p.errors[2].line == 18);
  CHECK_THAT(p.errors[2].reason, Catch::Contains("header declares 8"));
  CHECK(p.errors[3].line == 19);
  CHECK_THAT(p.errors[3].reason, Catch::Contains("outside the sample range"));
  CHECK(p.errors[4].line == 20);
  CHECK_THAT(p.errors[4].reason, Catch::Contains("control bytes"));
  CHECK(p.errors[5].line == 21);
  CHECK(p.errors[6].line == 22);
  CHECK_THAT(p.errors[6].reason, Catch::Contains("Sensors FOP"));
}

TEST_CASE("an overlong line is dropped with an error and parsing resumes") {
  std::string raw = slurp("redswallow_tdk.rslog");
  const auto first_chlog = raw.find("chlog");
  std::string s =
      raw.substr(0, first_chlog) + std::string(RedSwallowParser::kMaxLine + 10, '7') + "\r\n" + raw.substr(first_chlog);
  // Feed in small chunks so the overflow happens mid-line.
  std::vector<std::size_t> cuts;
  for (std::size_t c = 1000; c < s.size(); c += 1000) cuts.push_back(c);
  const Parsed p = parse_chunks(s, cuts);
  CHECK(p.records.size() == 4);
  REQUIRE(p.errors.size() == 1);
  CHECK_THAT(p.errors[0].reason, Catch::Contains("longer than"));
}

TEST_CASE("kit replies are comments and the start banner is text, not errors") {
  const Parsed p = parse_all("Hello Chirp! - SonicLib Example Application for ICU Sensors\r\n#rig ok start\r\n\r\n");
  CHECK(p.errors.empty());
  REQUIRE(p.texts.size() == 1);
  REQUIRE(p.comments.size() == 1);
  CHECK(p.comments[0] == "rig ok start");
}

TEST_CASE("kit timestamps go through float32 like ch_log_append") {
  CHECK(rs_kit_time_s(1234567) == Approx(1.234567).margin(1e-7));
  // After about 17 min the resolution is 64 µs: neighbouring microseconds collapse.
  const double t0 = rs_kit_time_s(1020000000ull);
  CHECK(rs_kit_time_s(1020000001ull) == t0);
  CHECK(rs_kit_time_s(1020000064ull) > t0);
}

TEST_CASE("range labels follow ch_log_init's arithmetic") {
  const auto l = rs_range_labels(15.68, 8, 0, 1);
  REQUIRE(l.size() == 8);
  CHECK(l[0] == Approx(0.2));
  CHECK(l[7] == Approx(1.6));
  CHECK(rs_range_labels(100.0, 10, 2, 2).size() == 4);
}
