// The eval-kit firmware (firmware_stub/evalkit, C) on the host with a scripted sensor and a
// hand-driven clock: the golden vectors (commands accepted, refusals with the codec's code,
// replies and the binary frame byte for byte), its parser against the C++ codec's on the same
// lines, the pitch-catch sequence with its trigger times, Red Swallow text a parser reads back,
// overruns when the host does not read, failed readouts, and !stop's flush.
#include <catch2/catch.hpp>

#include <fstream>
#include <map>
#include <sstream>

#include "evalkit_vectors.hpp"
#include "kitfw/kit.h"
#include "protocols/evalkit.hpp"
#include "protocols/redswallow.hpp"

extern "C" {
#include "kit_internal.h"
}

namespace ek = rig::protocols::evalkit;

namespace {

// Two ICU-10201 at 175 kHz; every receiver hears an echo at 56.25 cm with a ramp of IQ samples.
struct Board {
  kit_board_t b{};
  uint64_t now = 1'000'000, wake = UINT64_MAX;
  std::vector<std::pair<int, int>> triggers;  // (tx, rx) per trigger
  std::array<kit_ch_mode_t, 2> mode{};
  bool fail_readout = false;
  std::string uart;
  std::unique_ptr<kit_t> kit = std::make_unique<kit_t>();

  Board() {
    b.ctx = this;
    b.num_sensors = 2;
    b.uart_baud = 921600;
    b.default_tx_cycles = 40;
    b.ch_get_frequency = [](void*, uint8_t) -> uint32_t { return 175000; };
    b.ch_get_part_number = [](void*, uint8_t) -> uint16_t { return 10201; };
    b.ch_meas_config = [](void*, uint8_t, uint8_t, uint16_t, uint16_t, uint8_t) -> uint8_t { return KIT_RET_OK; };
    b.ch_set_mode = [](void* c, uint8_t d, kit_ch_mode_t m) -> uint8_t {
      me(c).mode.at(d) = m;
      return KIT_RET_OK;
    };
    b.ch_group_trigger = [](void* c) {
      auto& s = me(c);
      int tx = -1, rx = -1;
      for (int d = 0; d < 2; ++d) {
        if (s.mode[d] == KIT_CH_MODE_TRIGGERED_TX_RX) tx = d;
        if (s.mode[d] == KIT_CH_MODE_TRIGGERED_RX_ONLY) rx = d;
      }
      s.triggers.emplace_back(tx, rx);
    };
    b.ch_get_iq_data = [](void* c, uint8_t, kit_iq_sample_t* buf, uint16_t start, uint16_t n) -> uint8_t {
      if (me(c).fail_readout) return KIT_RET_ERR;
      for (uint16_t k = 0; k < n; ++k) buf[k] = {static_cast<int16_t>(-(start + k)), static_cast<int16_t>(start + k)};
      return KIT_RET_OK;
    };
    b.ch_get_range = [](void*, uint8_t, kit_ch_range_t t) -> uint32_t {
      return t == KIT_CH_RANGE_ECHO_ONE_WAY ? 18000u : 36000u;
    };
    b.ch_get_amplitude = [](void*, uint8_t) -> uint16_t { return 3001; };
    b.sensor_fault = [](void*, uint8_t) -> const char* { return nullptr; };
    b.timer_now_us = [](void* c) { return me(c).now; };
    b.timer_wake_at = [](void* c, uint64_t t) { me(c).wake = t; };
    b.uart_tx_kick = nullptr;
    kit_init(kit.get(), &b);
  }
  static Board& me(void* c) { return *static_cast<Board*>(c); }

  std::string read() {
    std::string out(kit_uart_tx_pending(kit.get()), '\0');
    out.resize(kit_uart_tx_take(kit.get(), reinterpret_cast<uint8_t*>(out.data()), out.size()));
    uart += out;
    return out;
  }
  std::string send(const std::string& line) {
    const std::string l = line + "\n";
    kit_uart_rx(kit.get(), reinterpret_cast<const uint8_t*>(l.data()), l.size());
    kit_poll(kit.get());
    return read();
  }
  /// Runs the clock to each wake-up in turn and answers every trigger with its data-ready.
  void run(int wakes, bool drain = true) {
    for (int i = 0; i < wakes && wake != UINT64_MAX; ++i) {
      now = wake;
      const std::size_t before = triggers.size();
      kit_poll(kit.get());
      for (std::size_t t = before; t < triggers.size(); ++t) {
        kit_data_ready(kit.get(), static_cast<uint8_t>(triggers[t].second));
        kit_poll(kit.get());
      }
      if (drain) read();
    }
  }
};

std::string hex(const std::string& b) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (unsigned char c : b) s += std::string{d[c >> 4], d[c & 15]};
  return s;
}

std::string first_line(const std::string& s) {
  return s.substr(0, s.find("\r\n"));
}

}  // namespace

TEST_CASE("the kit firmware against the protocol's golden vectors") {
  std::size_t seen = 0;
  for (const auto& [kind, text] : rig::test::evalkit_vectors()) {
    INFO(kind << " " << text);
    if (kind == "cmd") {
      Board k;
      const std::string r = first_line(k.send(text));
      // Accepted: whatever it answers, it is not a refusal of the line itself.
      CHECK(r.rfind("#rig err 1", 0) != 0);
      CHECK(r.rfind("#rig err 2", 0) != 0);
      ++seen;
    } else if (kind == "bad") {
      Board k;
      const auto sp = text.find(' ');
      const std::string line = text.substr(sp + 1);
      const auto codec = std::get<ek::EvalKitError>(ek::parse_command(line));
      CHECK(first_line(k.send(line)) == "#rig err " + text.substr(0, sp) + " " + codec.reason);
      ++seen;
    } else if (kind == "frame") {
      // The record the vector's comment describes, framed by the firmware.
      Board k;
      kit_t* kit = k.kit.get();
      kit->first = 250;
      kit->iq[0] = {100, -200};
      kit->iq[1] = {-3, 4};
      const kit_pending_t p{12345678, 0, 0, 0, 1, 3, 0};
      const std::size_t n = kit_format_binary(kit, &p, 18000, 3001, 2);
      CHECK(hex(std::string(kit->out, n)) == text);
      ++seen;
    }
  }
  CHECK(seen == 23);
  // The firmware's own replies parse and print back unchanged.
  Board k;
  for (const char* cmd : {"!hello", "!status", "!timing", "!cfg samples=330", "!mode binary", "!stop"}) {
    const std::string r = first_line(k.send(cmd));
    INFO(r);
    const auto parsed = ek::parse_reply(r);
    REQUIRE(parsed);
    CHECK(ek::format_reply(*parsed) == r);
  }
  CHECK(first_line(k.send("!hello")) == "#rig hello proto=1 fw=batrig-kit-" KIT_FW_VERSION
                                        " sensors=2 fop=A:175000,B:175000");
}

TEST_CASE("the firmware's parser and the C++ codec refuse the same lines with the same words") {
  const std::vector<std::string> lines = {"!cfg",
                                          "!cfg odr=",
                                          "!cfg =4",
                                          "!cfg odr=4 samples=341",
                                          "!cfg first=-1",
                                          "!cfg count=99999999999999999999",
                                          "!cfg txcycles=201",
                                          "!cfg pretrig=2",
                                          "!cfg odr=16",
                                          "!seq",
                                          "!seq AB BA",
                                          "!seq A",
                                          "!seq ABC",
                                          "!seq AI",
                                          "!seq AB@",
                                          "!seq AB@x",
                                          "!seq AB@-5",
                                          "!seq ,,,",
                                          "!seq AB,BA,AB,BA,AB,BA,AB,BA,AB,BA,AB,BA,AB,BA,AB,BA,AB",
                                          "!start count=0",
                                          "!start period=4000000001",
                                          "!start count=1 bogus",
                                          "!start speed=1",
                                          "!stop now",
                                          "!status x",
                                          "!timing 1",
                                          "!once 2",
                                          "!mode",
                                          "!mode text binary",
                                          "!",
                                          "!!",
                                          "!HELLO",
                                          "x",
                                          " !hello",
                                          "!hello\t",
                                          "!cfg\todr=4\tsamples=12"};
  for (const auto& line : lines) {
    INFO(line);
    Board k;
    const std::string reply = first_line(k.send(line));
    const auto codec = ek::parse_command(line);
    if (const auto* e = std::get_if<ek::EvalKitError>(&codec)) {
      CHECK(reply == "#rig err " + std::to_string(static_cast<int>(e->code)) + " " + e->reason);
    } else {
      CHECK(reply.rfind("#rig err 1 ", 0) != 0);
      CHECK(reply.rfind("#rig err 2 ", 0) != 0);
    }
  }
  // A line over 80 characters is refused once, then discarded up to its end.
  Board k;
  CHECK(k.send("!" + std::string(100, 'x')) == "#rig err 7 line longer than 80 characters\r\n");
  CHECK(first_line(k.send("!status")).rfind("#rig status state=idle", 0) == 0);
}

TEST_CASE("a counted pitch-catch run on a scripted sensor: A to B, B to A, on schedule, in Red Swallow") {
  Board k;
  CHECK(first_line(k.send("!cfg samples=64")) == "#rig ok cfg");
  const std::string timing = first_line(k.send("!timing"));
  const auto tr = std::get<ek::TimingReply>(*ek::parse_reply(timing));
  CHECK(tr.min_gap_us == kit_min_gap_us(k.kit.get()));
  k.send("!start count=3 period=20000");
  k.run(20);
  REQUIRE(k.triggers.size() == 6);
  for (std::size_t i = 0; i < 6; ++i)
    CHECK(k.triggers[i] == std::pair<int, int>(static_cast<int>(i % 2), 1 - static_cast<int>(i % 2)));
  rig::protocols::RedSwallowParser p;
  p.feed(k.uart);
  p.finish();
  std::vector<rig::protocols::RsRecord> recs;
  while (auto e = p.poll())
    if (auto* r = std::get_if<rig::protocols::RsRecord>(&*e)) recs.push_back(*r);
  CHECK(p.stats().errors == 0);
  REQUIRE(recs.size() == 6);
  REQUIRE(p.header().sensors.size() == 2);
  CHECK(p.header().sensors[0].nb_samples == 64);
  for (std::size_t i = 0; i < recs.size(); ++i) {
    CHECK(recs[i].tx_id == static_cast<int>(i % 2));
    CHECK(recs[i].annotation == i % 2);
    CHECK(recs[i].range_cm == Approx(56.3));  // 36000/2 q5 = 562.5 mm, printed as SonicLib rounds
    CHECK(recs[i].amplitude == 3001u);
    REQUIRE(recs[i].iq.size() == 64u);
    CHECK(recs[i].iq[5].i == 5);
    CHECK(recs[i].iq[5].q == -5);
  }
  // Slots at the minimum gap, cycles at the period, on the kit's float32 clock.
  CHECK(recs[1].time_s - recs[0].time_s == Approx(tr.min_gap_us * 1e-6).margin(2e-6));
  CHECK(recs[2].time_s - recs[0].time_s == Approx(0.020).margin(2e-6));
  CHECK_THAT(k.uart, Catch::Contains("#rig done records=6\r\n"));
  CHECK(first_line(k.send("!status")) ==
        "#rig status state=idle log_id=1 records=6 overruns=0 odr=2 samples=64 first=0 count=0 mode=text fault=none");
}

TEST_CASE("a host that stops reading: records beyond the buffer are overruns, replies still get through") {
  Board k;
  k.send("!start");   // the header leaves first (the firmware waits for it)
  k.run(200, false);  // then 340-sample text records, nothing drained
  const std::string out = k.send("!stop");
  const auto st = std::get<ek::StatusReply>(*ek::parse_reply(first_line(k.send("!status"))));
  CHECK(st.overruns > 0);
  CHECK(st.records > 0);
  CHECK(st.records + st.overruns == k.triggers.size());
  CHECK(st.records * 4000 < EVALKIT_UART_BUFFER_BYTES + 5000);  // what fitted the buffer
  CHECK_THAT(out, Catch::Contains("#rig ok stop"));
}

TEST_CASE("a failed readout is a lost record, and !stop answers after the records already triggered") {
  Board k;
  k.send("!mode binary");
  k.fail_readout = true;
  k.send("!once");  // one sequence: A→B and B→A
  k.run(5);
  CHECK(std::get<ek::StatusReply>(*ek::parse_reply(first_line(k.send("!status")))).overruns == 2);
  k.fail_readout = false;
  // Trigger one slot, stop before its data-ready: the reply waits for the record.
  k.send("!start");
  k.now = k.wake;
  kit_poll(k.kit.get());
  REQUIRE(k.triggers.size() == 3);
  CHECK(k.send("!stop").empty());
  kit_data_ready(k.kit.get(), 1);
  kit_poll(k.kit.get());
  const std::string out = k.read();
  REQUIRE(out.size() > 8);
  CHECK(static_cast<uint8_t>(out[0]) == EVALKIT_FRAME_MAGIC0);  // the record first
  CHECK(out.substr(out.size() - 14) == "#rig ok stop\r\n");
  // A busy kit refuses what would change the run.
  k.send("!start");
  CHECK(first_line(k.send("!cfg samples=10")) == "#rig err 3 !cfg not allowed while streaming: !stop first");
  CHECK_THAT(k.send("!seq AB,BA@100"), Catch::Contains("#rig err 3"));
}

TEST_CASE("the firmware refuses schedules faster than the rules with the reason") {
  Board k;
  const uint32_t gap = kit_min_gap_us(k.kit.get());
  CHECK_THAT(first_line(k.send("!seq AB,BA@" + std::to_string(gap - 1))),
             Catch::StartsWith("#rig err 6 slot 1 gap " + std::to_string(gap - 1) + " us < minimum " +
                               std::to_string(gap) + " us (record 3885 us + kit overhead"));
  CHECK(first_line(k.send("!seq AB,BA@" + std::to_string(gap))) == "#rig ok seq");
  CHECK(first_line(k.send("!start period=100")) ==
        "#rig err 6 period 100 us < sequence length " + std::to_string(2 * gap) + " us");
  CHECK_THAT(first_line(k.send("!cfg samples=340 odr=8")),
             Catch::StartsWith("#rig err 6 with this configuration the sequence breaks timing: slot 1 gap"));
  CHECK(first_line(k.send("!cfg first=300 count=64")) ==
        "#rig err 2 readout window first=300 count=64 exceeds samples=340");
  CHECK(first_line(k.send("!seq AC")) == "#rig err 2 this kit has sensors A and B only");
}
