// Grbl codec: line intake (real-time bytes, comments, overflow), word parsing, printFloat,
// status reports (format, parse, tolerance), response classification.
#include <catch2/catch.hpp>

#include <cmath>

#include "protocols/grbl.hpp"

namespace g = rig::protocols::grbl;

TEST_CASE("line intake pulls real-time bytes out anywhere and cleans lines like Grbl") {
  g::LineIntake in;
  std::vector<g::LineIntake::Item> items;
  in.feed("g1 x-1?0 (comment) f100;rest\r\nG0", items);
  in.feed("X-2\n", items);
  REQUIRE(items.size() == 4);
  CHECK(std::get<g::LineIntake::Realtime>(items[0]).byte == '?');
  CHECK(std::get<g::LineIntake::Line>(items[1]).text == "G1X-10F100");
  CHECK(std::get<g::LineIntake::Line>(items[2]).text.empty());  // the \n of CR LF
  CHECK(std::get<g::LineIntake::Line>(items[3]).text == "G0X-2");
  items.clear();
  in.feed(std::string(100, 'X') + "\n", items);
  CHECK(std::get<g::LineIntake::Line>(items[0]).overflow);
  items.clear();
  in.feed("\x18\x85!~", items);
  CHECK(items.size() == 4);
}

TEST_CASE("words, numbers and Grbl's errors 1 and 2") {
  const auto w = std::get<std::vector<g::Word>>(g::parse_words("G1X-1.5F+100"));
  REQUIRE(w.size() == 3);
  CHECK(w[1].value == -1.5);
  CHECK(w[1].has_fraction);
  CHECK(w[2].value == 100);
  CHECK(std::get<int>(g::parse_words("X")) == 2);
  CHECK(std::get<int>(g::parse_words("X.")) == 2);
  CHECK(std::get<int>(g::parse_words("%")) == 1);
  CHECK(std::get<int>(g::parse_words("X1.2.3")) == 1);
}

TEST_CASE("printFloat rounds half up on the magnitude and keeps the sign") {
  CHECK(g::format_number(1.0005, 3) == "1.001");
  CHECK(g::format_number(-0.0004, 3) == "-0.000");
  CHECK(g::format_number(1000, 0) == "1000");
  // Beyond 64 bits of scaled digits (a fuzzed report, never a real travel): printf's digits.
  CHECK(g::format_number(-3.5e25, 3) == "-34999999999999999949668352.000");
  CHECK(g::format_number(NAN, 3) == "nan");
  CHECK(g::format_number(0.01, 3) == "0.010");
}

TEST_CASE("status reports format and parse, tolerating missing and reordered fields") {
  g::Status s;
  s.state = "Hold";
  s.substate = 1;
  s.pos = {-12.5, 0, -3};
  s.feed = 1500;
  s.wco = std::array<double, 3>{0, 0, 0};
  s.pins = "XZ";
  const std::string txt = g::format_status(s);
  CHECK(txt == "<Hold:1|MPos:-12.500,0.000,-3.000|FS:1500,0|Pn:XZ|WCO:0.000,0.000,0.000>");
  const auto p = g::parse_status(txt + "\r\n");
  REQUIRE(p);
  CHECK(p->state == "Hold");
  CHECK(p->substate == 1);
  CHECK(p->pos[0] == -12.5);
  CHECK(p->pins == "XZ");
  const auto q = g::parse_status("<Idle|FS:0,0|Ln:5|WPos:1.000,2.000,3.000|A:SF>");
  REQUIRE(q);
  CHECK_FALSE(q->machine);
  CHECK(q->pos[2] == 3.0);
  CHECK_FALSE(g::parse_status("<Idle|FS:0,0>"));  // no position
  CHECK_FALSE(g::parse_status("<Idle|MPos:1,x,3>"));
  CHECK_FALSE(g::parse_status("Idle|MPos:0,0,0"));
}

TEST_CASE("responses are classified") {
  CHECK(std::holds_alternative<g::Ok>(g::classify("ok\r\n")));
  CHECK(std::get<g::Error>(g::classify("error:22")).code == 22);
  CHECK(std::get<g::Alarm>(g::classify("ALARM:2")).code == 2);
  CHECK(std::get<g::Message>(g::classify("[MSG:Reset to continue]")).text == "Reset to continue");
  CHECK(std::get<g::Feedback>(g::classify("[VER:1.1h.20190830:]")).kind == "VER");
  CHECK(std::get<g::Setting>(g::classify("$110=90000.000")).number == 110);
  CHECK(std::get<g::Banner>(g::classify("Grbl 1.1h ['$' for help]")).version == "1.1h");
  CHECK(std::holds_alternative<g::Status>(g::classify("<Idle|MPos:0.000,0.000,0.000|FS:0,0>")));
  CHECK(std::holds_alternative<g::Unknown>(g::classify("error:x")));
  CHECK(std::string(g::error_text(9)).find("alarm") != std::string::npos);
}

TEST_CASE("settings: which exist, how $$ prints them, what differs from a bench") {
  namespace gs = g::setting;
  CHECK(g::is_setting(110));
  CHECK(g::is_setting(132));
  CHECK_FALSE(g::is_setting(133));
  CHECK_FALSE(g::is_setting(7));
  CHECK(g::format_setting(gs::kMaxRate, 90000) == "$110=90000.000");
  CHECK(g::format_setting(gs::kSoftLimits, 1) == "$20=1");
  CHECK(g::format_setting(30, 1000) == "$30=1000");  // RPM: whole numbers
  const g::Settings want = {{20, 1}, {100, 80}, {110, 90000}};
  // Equal at the printed precision (3 decimals) counts as equal; a missing one is a difference.
  CHECK(g::compare_settings({{20, 1}, {100, 80.0004}, {110, 90000}}, want).empty());
  const auto d = g::compare_settings({{20, 0}, {100, 80.001}}, want);
  REQUIRE(d.size() == 3);
  CHECK(g::describe(d[0]) == "$20=0 (soft limits; wanted 1)");
  CHECK(g::describe(d[1]) == "$100=80.001 (X steps/mm; wanted 80.000)");
  CHECK(g::describe(d[2]) == "$110 missing (X max rate (mm/min); wanted 90000.000)");
}

TEST_CASE("status reports with buffer counts or overrides that are not small whole numbers are malformed") {
  CHECK(g::parse_status("<Idle|MPos:0.000,0.000,0.000|Bf:15,128|FS:0,0|Ov:100,100,100>"));
  CHECK_FALSE(g::parse_status("<Idle|MPos:0.000,0.000,0.000|Bf:1e30,128>"));  // was cast to int (undefined)
  CHECK_FALSE(g::parse_status("<Idle|MPos:0.000,0.000,0.000|Bf:15.5,128>"));
  CHECK_FALSE(g::parse_status("<Idle|MPos:0.000,0.000,0.000|Ov:100,-1,100>"));
}
