// fuzz-seeds OUT_DIR: writes each harness's seed corpus, OUT_DIR/<harness>/, and its dictionary,
// OUT_DIR/<harness>.dict, from the golden vectors (protocols/vectors, tests/golden), the
// fixtures and the codecs' own encoders (the values the unit tests pin), so the seeds follow
// the wire formats as they change. scripts/fuzz and the replay tests run it first.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "protocols/crtp.hpp"
#include "protocols/evalkit.hpp"
#include "protocols/grbl.hpp"
#include "protocols/natnet.hpp"
#include "rig/analysis/recording_context.hpp"
#include "rig/sweep/bench.hpp"

namespace fs = std::filesystem;
namespace p = rig::protocols;

namespace {

const fs::path kSrc = RIG_SOURCE_DIR;

std::string slurp(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  if (!in) throw std::runtime_error("fuzz-seeds: cannot read " + f.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class Corpus {
 public:
  Corpus(const fs::path& out, const std::string& harness) : dir_(out / harness), dict_(out / (harness + ".dict")) {
    fs::create_directories(dir_);
  }
  void seed(const std::string& bytes) {
    std::ofstream(dir_ / ("seed-" + std::to_string(n_++)), std::ios::binary) << bytes;
  }
  void word(const std::string& w) { words_.insert(w); }
  ~Corpus() {
    if (words_.empty()) return;  // libFuzzer refuses an empty dictionary
    std::ofstream d(dict_);
    for (const auto& w : words_) {
      d << '"';
      for (unsigned char c : w) {
        if (c == '"' || c == '\\')
          d << '\\' << c;
        else if (c >= 0x20 && c < 0x7f)
          d << c;
        else
          d << "\\x"
            << "0123456789abcdef"[c >> 4] << "0123456789abcdef"[c & 15];
      }
      d << "\"\n";
    }
  }

 private:
  fs::path dir_, dict_;
  int n_ = 0;
  std::set<std::string> words_;
};

void grbl(const fs::path& out) {
  Corpus c(out, "grbl");
  c.seed(slurp(kSrc / "tests/golden/grbl.errors_and_alarms.txt"));
  c.seed("$X\n$H\nG21 G90\nG1 X-700 F3000 ; to the start\n?\x18~!\n$$\n$I\n$#\n");
  p::grbl::Status s;
  s.state = "Run";
  s.pos = {-123.456, 0, 0};
  s.buffer = std::make_pair(14, 127);
  s.feed = 3000;
  s.pins = "X";
  c.seed(p::grbl::format_status(s) + "\r\nok\r\nerror:9\r\nALARM:1\r\n[MSG:Reset to continue]\r\n$110=3000.000\r\n");
  for (const char* w : {"ok",      "error:", "ALARM:", "<Idle|", "<Run|", "<Hold:0|",
                        "<Alarm|", "MPos:",  "WPos:",  "|Bf:",   "|FS:",  "|F:",
                        "|WCO:",   "|Ov:",   "|Pn:",   "[MSG:",  "[GC:",  "$H",
                        "$X",      "$$",     "G1",     "G90",    "G21",   "F",
                        "X",       "(",      ")",      ";",      "\r\n",  "Grbl 1.1h ['$' for help]"})
    c.word(w);
}

void crtp(const fs::path& out) {
  Corpus c(out, "crtp");
  auto packet = [&](uint8_t port, uint8_t channel, const std::string& data) {
    p::crtp::Packet pk{port, channel, data, true};
    c.seed(pk.bytes());
    return pk.bytes();
  };
  packet(p::crtp::port::kGenericSetpoint, 0, p::crtp::encode_velocity_world_setpoint(0.5f, 0, 0, 0));
  packet(p::crtp::port::kGenericSetpoint, 0, p::crtp::encode_hover_setpoint(0.3f, 0, 0, 0.4f));
  packet(p::crtp::port::kGenericSetpoint, 0, p::crtp::encode_position_setpoint(1, 2, 0.5f, 90));
  packet(p::crtp::port::kGenericSetpoint, 0, p::crtp::encode_stop_setpoint());
  packet(p::crtp::port::kLog, 0, p::crtp::encode_toc_item({7, p::crtp::ltype::kFloat, "stateEstimate", "vx"}));
  packet(p::crtp::port::kLog, 2, p::crtp::encode_log_data({3, 0x123456, std::string("\x00\x00\x80\x3f", 4)}));
  std::string value(1, static_cast<char>(p::crtp::ltype::kFp16));
  p::crtp::pack_log_value(value, p::crtp::ltype::kFp16, 1.5);
  c.seed(value);
  p::crtp::cpx::Message m{p::crtp::cpx::kHost, p::crtp::cpx::kStm32, p::crtp::cpx::kCrtp, true,
                          packet(p::crtp::port::kGenericSetpoint, 0, p::crtp::encode_stop_setpoint())};
  c.seed(p::crtp::cpx::cts() + p::crtp::cpx::encode(m) + p::crtp::cpx::encode(m));
  c.word(p::crtp::cpx::cts());
}

void evalkit(const fs::path& out) {
  Corpus c(out, "evalkit");
  c.seed(slurp(kSrc / "protocols/vectors/evalkit_v1.txt"));
  p::evalkit::BinaryRecord r;
  r.log_id = 1;
  r.tx_id = 0;
  r.rx_id = 1;
  r.time_us = 1048576050;
  r.range_q5 = 5 * 32 * 100;
  r.first = 60;
  r.iq = {{10, -20}, {300, 400}, {-5, 7}};
  std::string frames = "#rig ok start\n";
  p::evalkit::encode_frame(frames, r);
  r.iq.clear();
  p::evalkit::encode_frame(frames, r);
  c.seed(frames + "#rig done 2\n");
  for (const char* w :
       {"!hello",          "!cfg", "!seq",     "!start",    "!stop",       "!once",        "!status",      "!timing",
        "!mode",           "odr=", "samples=", "first=",    "count=",      "tx_cycles=",   "pretrigger=",  "period=",
        "binary",          "text", "#rig ok ", "#rig err ", "#rig hello ", "#rig status ", "#rig timing ", "#rig done ",
        "\xa5\x5a\x01\x01"})
    c.word(w);
}

void natnet(const fs::path& out) {
  Corpus c(out, "natnet");
  // The first byte picks the version (fuzz_natnet.cpp): 3 is 4.1, what Motive streams.
  const std::string v41(1, '\x03'), v30(1, '\x00');
  c.seed(v41 + p::natnet::encode_server_info({}));
  p::natnet::ModelDef m;
  p::natnet::RigidBodyDescription rb;
  rb.name = "cf";
  rb.markers = {{0.01f, 0, 0}, {-0.01f, 0, 0}};
  rb.marker_names = {"a", "b"};
  m.rigid_bodies.push_back(rb);
  m.marker_sets.push_back({"cf", {"a", "b"}});
  c.seed(v41 + p::natnet::encode_model_def(m, p::natnet::kStreamVersion));
  c.seed(v30 + p::natnet::encode_model_def(m, {3, 0, 0, 0}));
  p::natnet::Frame f;
  f.frame_number = 42;
  f.marker_sets.push_back({"cf", {{0.1f, 0.2f, 0.3f}}});
  f.bodies.push_back({});
  f.labeled_markers.push_back({p::natnet::marker_id(1, 1), {0.1f, 0.2f, 0.3f}, 0.01f, 0, 0});
  f.timestamp_s = 12.5;
  c.seed(v41 + p::natnet::encode_frame(f, p::natnet::kStreamVersion));
  c.seed(v30 + p::natnet::encode_frame(f, {3, 0, 0, 0}));
  c.seed(v41 + p::natnet::encode_echo_response(1, 2));
}

void redswallow(const fs::path& out) {
  Corpus c(out, "redswallow");
  for (const char* f : {"redswallow_tdk.rslog", "redswallow_chirp_amp.rslog"})
    c.seed(slurp(kSrc / "protocols/vectors" / f));
  for (const char* w :
       {"# TDK InvenSense", "# sample rate: ", "# Decimation factor: ", "# Content: iq", "# Content: amp",
        "# Sensors ID: ", "# Sensors FOP: ", "# Sensors NB Samples: ", "chlog, ", "\r\n", "0xFFFFFFFF"})
    c.word(w);
}

void http(const fs::path& out) {
  Corpus c(out, "http");
  const auto doc = nlohmann::json::parse(slurp(kSrc / "protocols/openapi.json"));
  int n = 0;
  for (const auto& [path, ops] : doc.at("paths").items()) {
    c.word(path);
    for (const auto& [method, op] : ops.items()) {
      std::string m = method, target = path;
      for (char& ch : m) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      for (std::size_t i; (i = target.find('{')) != std::string::npos;)
        target.replace(i, target.find('}') - i + 1, "1");
      if (n++ % 3 == 0) target += "?limit=5&cursor=a%20b";
      const std::string body = m == "POST" ? R"({"file":"demo.json","operator":"sim","who":"fuzz"})" : "";
      c.seed(m + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer x\r\n" +
             (body.empty()
                  ? ""
                  : "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n") +
             "\r\n" + body);
    }
  }
  c.seed("POST /api/v1/runs HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n4\r\n{\"a\"\r\n1\r\n}\r\n0\r\n\r\n");
  for (const char* w : {"GET ", "POST ", "DELETE ", "HEAD ", "OPTIONS ", " HTTP/1.1\r\n", " HTTP/1.0\r\n",
                        "Content-Length: ", "Transfer-Encoding: chunked\r\n", "Connection: close\r\n", "%2F", "%00",
                        "%", "+", "?", "&", "="})
    c.word(w);
}

void config(const fs::path& out) {
  Corpus c(out, "config");
  // The first byte picks the reader (fuzz_config.cpp): 0 bench, 1 sweep, 2 job, 3 scenario,
  // 4 surface, 5 world, 6 recording context.
  const std::pair<char, fs::path> files[] = {{0, "fixtures/bench-sim.json"},
                                             {0, "fixtures/bench-example.json"},
                                             {1, "fixtures/sweeps/demo.json"},
                                             {1, "fixtures/sweeps/paper.json"},
                                             {1, "fixtures/sweeps/calibration.json"},
                                             {2, "fixtures/jobs/nightly-demo.json"},
                                             {3, "fixtures/scenarios/demo_table.json"},
                                             {4, "fixtures/surfaces/carpet.json"},
                                             {5, "fixtures/sim.json"}};
  for (const auto& [reader, f] : files) {
    const std::string text = slurp(kSrc / f);
    c.seed(std::string(1, reader) + text);
    // Every key in the fixtures, quoted as it appears.
    std::function<void(const nlohmann::json&)> keys = [&](const nlohmann::json& j) {
      if (j.is_object())
        for (const auto& [k, v] : j.items()) {
          c.word("\"" + k + "\":");
          keys(v);
        }
      if (j.is_array())
        for (const auto& v : j) keys(v);
    };
    keys(nlohmann::json::parse(text));
  }
  // 6: a recording context as rigd stores it (analysis::recording_context of a default point).
  c.seed(std::string(1, 6) +
         rig::analysis::recording_context(rig::analysis::PointRecording{}, rig::sweep::KitBench{}).dump());
  for (const char* w : {"null", "true", "false", "[]", "{}", "-1", "1e308", "0.0", "\"\""}) c.word(w);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz-seeds OUT_DIR\n";
    return 2;
  }
  try {
    const fs::path out = argv[1];
    grbl(out);
    crtp(out);
    evalkit(out);
    natnet(out);
    redswallow(out);
    http(out);
    config(out);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
  return 0;
}
