// The NatNet codec (protocols/natnet.hpp) against bytes from a real Motive: the 3.0 layout is
// pinned by datagrams Motive 2.1.0.0 sent to libNatNet 3.0 (decoded, then re-encoded byte for
// byte), the 4.1 layout by byte counts derived from the SDK 4.x samples' parsers
// (protocols/docs/natnet-notes.md §3, §4), and every decoder by truncated input.
#include <catch2/catch.hpp>

#include <cstring>

#include "le_bytes.hpp"
#include "protocols/natnet.hpp"

namespace nn = rig::protocols::natnet;

namespace {

std::string unhex(std::string_view h) {
  std::string o;
  for (std::size_t i = 0; i + 1 < h.size(); i += 2)
    o += static_cast<char>(std::stoi(std::string(h.substr(i, 2)), nullptr, 16));
  return o;
}
using rig::test::le_at;
std::string_view payload(const std::string& d) {
  return std::string_view(d).substr(4);
}

// Captured from a real Motive 2.1.0.0 (NatNet 3.0.0.0) by Matthew Edwards: mje-nz/python_natnet
// test_data/raw/traffic.pcapng (server info) and test_data/{mocapframe,modeldef}_packet_v3.bin
// (BSD 3-Clause, © 2017 Matthew Edwards). Whole datagrams, header included.
// NAT_SERVERINFO (Motive 2.1.0.0, NatNet 3.0.0.0, multicast); garbage after the name's NUL: 283 bytes.
const std::string kServerInfo = unhex(
    "010017014d6f7469766500696200ae14490100000002000000ffffffff00000000000000000000000005000000dd0625"
    "3e44920f3d8ad003bd2178fcbc58f2223d9524b4bc2008403eedbc08bd8ca2173e3b5699bd91378c3895da063d77b96d"
    "bd82d502bd22170cbe000000000000000000000000000000000000000000000000526163655175616400050000004d61"
    "726b657231004d61726b657232004d61726b657233004d61726b657234004d61726b6572350000000000616c6c000500"
    "000052616365517561645f310052616365517561645f320052616365517561645f330052616365517561645f34005261"
    "6365517561645f350000000000000000000000000201000003000000938c320000000000e70501efff2a63");
// NAT_FRAMEOFDATA 162734: rigid body 2 (5 markers) tracked, 6 labelled markers: 336 bytes.
const std::string kFrame = unhex(
    "07004c01ae7b02000000000005000000f844023ebea4c03fa6c562bf3800563e24dcbd3fdd5136bf965b3bbd6a2cb73f"
    "39d054bfbeb0393e67c9b73ff45127bf668ea43e4b13b53f94c140bf010000000200000024a2323e9a3bb93f59fb3bbf"
    "349e5fbdf78b023f8402333dcb7b5bbfda0f073a0100000000000600000001000200f844023ebea4c03fa6c562bf90a2"
    "af3c0a00c08f5939020002003800563e24dcbd3fdd5136bf9416ab3c0a0038500d3a03000200965b3bbd6a2cb73f39d0"
    "54bfcb77aa3c0a00e5a5343a04000200beb0393e67c9b73ff45127bf16db9d3c0a00032fc93905000200668ea43e4b13"
    "b53f94c140bf82dfad3c0a00b5a7263a57c3000040e92e3ef9fac03f9e1957bf0421a53c12003ea3123a000000000000"
    "000000000000000000007777777777309540d613d8cd49010000904fd8cd49010000f25ad8cd49010000000000000000");
// NAT_MODELDEF: rigid body "RaceQuad" (id 2, 5 markers), marker sets "RaceQuad" and "all": 249 bytes.
const std::string kModelDef = unhex(
    "0500f500030000000100000052616365517561640002000000ffffffff00000000000000000000000005000000dd0625"
    "3e44920f3d8ad003bd2178fcbc58f2223d9524b4bc2008403eedbc08bd8ca2173e3b5699bd91378c3895da063d77b96d"
    "bd82d502bd22170cbe000000000000000000000000000000000000000000000000526163655175616400050000004d61"
    "726b657231004d61726b657232004d61726b657233004d61726b657234004d61726b6572350000000000616c6c000500"
    "000052616365517561645f310052616365517561645f320052616365517561645f330052616365517561645f34005261"
    "6365517561645f3500");

constexpr nn::Version k30{3, 0, 0, 0}, k41{4, 1, 0, 0};

}  // namespace

TEST_CASE("natnet: a real Motive server info decodes and ours matches it past the name") {
  REQUIRE(kServerInfo.size() == 283);
  const auto m = nn::split(kServerInfo);
  REQUIRE(m);
  CHECK(m->first.id == nn::kServerInfo);
  CHECK(m->first.size == 279);
  const auto si = nn::decode_server_info(m->second);
  REQUIRE(si);
  CHECK(si->app_name == "Motive");  // up to the NUL: the garbage after it is ignored
  CHECK(si->app_version == nn::Version{2, 1, 0, 0});
  CHECK(si->natnet_version == nn::Version{3, 0, 0, 0});
  CHECK(si->clock_hz == 3312787u);
  CHECK(si->data_port == 1511);
  CHECK(si->multicast);
  CHECK(si->multicast_group == std::array<uint8_t, 4>{239, 255, 42, 99});
  const std::string ours = nn::encode_server_info(*si);
  REQUIRE(ours.size() == kServerInfo.size());
  CHECK(ours.substr(0, 4) == kServerInfo.substr(0, 4));
  CHECK(ours.substr(4 + 256) == kServerInfo.substr(4 + 256));

  // Our defaults are the pair Motive 3.1 announces.
  const std::string d = nn::encode_server_info({});
  CHECK(static_cast<int>(d[4 + 256]) == 3);
  CHECK(static_cast<int>(d[4 + 257]) == 1);
  CHECK(static_cast<int>(d[4 + 260]) == 4);
  CHECK(static_cast<int>(d[4 + 261]) == 1);
  CHECK(d[4 + 274] == 0);  // unicast
}

TEST_CASE("natnet: a real Motive 3.0 frame decodes with 26-byte labelled markers and re-encodes byte for byte") {
  const auto m = nn::split(kFrame);
  REQUIRE(m);
  CHECK(m->first.size == 332);
  const auto f = nn::decode_frame(m->second, k30);
  REQUIRE(f);
  CHECK(f->frame_number == 162734);
  CHECK(f->marker_sets.empty());
  CHECK(f->other_markers.size() == 5);
  REQUIRE(f->bodies.size() == 1);
  CHECK(f->bodies[0].id == 2);
  CHECK(f->bodies[0].tracked);
  CHECK(f->bodies[0].mean_error == Approx(0.000515).margin(1e-6));
  REQUIRE(f->labeled_markers.size() == 6);
  for (int i = 0; i < 5; ++i) {
    const auto& lm = f->labeled_markers[static_cast<std::size_t>(i)];
    CHECK(lm.id == nn::marker_id(2, i + 1));  // the rigid body's id, then the 1-based marker index
    CHECK(lm.params == (nn::kMarkerPointCloudSolved | nn::kMarkerHasModel));
    CHECK(lm.size == Approx(0.02).margin(0.002));  // marker diameter, metres
    CHECK(lm.residual < 0.001f);
    CHECK(lm.pos == f->other_markers[static_cast<std::size_t>(i)]);
  }
  CHECK(f->labeled_markers[5].id == 50007);  // an unlabelled point: model 0
  CHECK(f->labeled_markers[5].params == (nn::kMarkerPointCloudSolved | nn::kMarkerUnlabeled));
  CHECK(f->timestamp_s == Approx(162734 / 120.0).epsilon(1e-9));
  CHECK(f->data_received_ticks > f->mid_exposure_ticks);
  CHECK(f->transmit_ticks > f->data_received_ticks);
  CHECK(f->params == 0);
  CHECK(nn::encode_frame(*f, k30) == kFrame);
}

TEST_CASE("natnet: a real Motive 3.0 model definition decodes and re-encodes byte for byte") {
  const auto m = nn::split(kModelDef);
  REQUIRE(m);
  const auto md = nn::decode_model_def(m->second, k30);
  REQUIRE(md);
  REQUIRE(md->rigid_bodies.size() == 1);
  const auto& b = md->rigid_bodies[0];
  CHECK(b.name == "RaceQuad");
  CHECK(b.id == 2);
  CHECK(b.parent == -1);
  CHECK(b.offset == std::array<float, 3>{0, 0, 0});
  REQUIRE(b.markers.size() == 5);
  CHECK(b.markers[0][0] == Approx(0.1612).margin(1e-4));
  CHECK(b.markers[0][1] == Approx(0.0351).margin(1e-4));
  CHECK(b.markers[0][2] == Approx(-0.0322).margin(1e-4));
  CHECK(b.marker_names.empty());  // 3.x has none
  REQUIRE(md->marker_sets.size() == 2);
  CHECK(md->marker_sets[0].name == "RaceQuad");
  CHECK(md->marker_sets[0].markers == std::vector<std::string>{"Marker1", "Marker2", "Marker3", "Marker4", "Marker5"});
  CHECK(md->marker_sets[1].name == "all");
  CHECK(md->marker_sets[1].markers ==
        std::vector<std::string>{"RaceQuad_1", "RaceQuad_2", "RaceQuad_3", "RaceQuad_4", "RaceQuad_5"});
  CHECK(nn::encode_model_def(*md, k30) == kModelDef);
}

TEST_CASE("natnet: the 4.1 frame carries a byte count per section and an asset section and a precision timestamp") {
  auto f = *nn::decode_frame(payload(kFrame), k30);
  f.marker_sets = {{"RaceQuad", {f.other_markers.begin(), f.other_markers.end()}}};
  f.precision_s = 7;
  f.precision_frac_s = 9;
  const std::string d = nn::encode_frame(f, k41);
  // 3.0's 332 bytes + a marker set ("RaceQuad\0" + count + 5 × 12) + 7 section byte counts + the
  // asset section (count, byte count) + the precision timestamp (2 × u32).
  const std::size_t set = 9 + 4 + 60;
  REQUIRE(le_at<uint16_t>(d, 2) == 332 + set + 7 * 4 + 8 + 8);
  REQUIRE(d.size() == 4u + le_at<uint16_t>(d, 2));
  std::size_t o = 4 + 4;  // header, frame number
  auto section = [&](int32_t count, int32_t bytes) {
    CHECK(le_at<int32_t>(d, o) == count);
    CHECK(le_at<int32_t>(d, o + 4) == bytes);
    o += 8 + static_cast<std::size_t>(bytes);
  };
  section(1, static_cast<int32_t>(set));  // marker sets
  section(5, 5 * 12);                     // other markers
  section(1, 38);                         // rigid bodies
  section(0, 0);                          // skeletons
  section(0, 0);                          // assets
  section(6, 6 * 26);                     // labelled markers
  section(0, 0);                          // force plates
  section(0, 0);                          // devices
  o += 8 + 8 + 24;                        // timecode, sub, timestamp, three tick stamps
  CHECK(le_at<uint32_t>(d, o) == 7);
  CHECK(le_at<uint32_t>(d, o + 4) == 9);
  CHECK(le_at<int16_t>(d, o + 8) == 0);
  CHECK(le_at<int32_t>(d, o + 10) == 0);  // end of data
  CHECK(o + 14 == d.size());

  const auto back = nn::decode_frame(payload(d), k41);
  REQUIRE(back);
  CHECK(nn::encode_frame(*back, k41) == d);
  CHECK(back->marker_sets.at(0).name == "RaceQuad");
  CHECK(back->labeled_markers.at(3).id == nn::marker_id(2, 4));
  CHECK(back->precision_frac_s == 9);

  // natnet-notes.md §4: one rigid body, everything else empty, is 160 bytes in 4.1.
  nn::Frame one;
  one.bodies.resize(1);
  CHECK(nn::encode_frame(one, k41).size() == 4 + 160);
  CHECK(nn::encode_frame(one, k30).size() == 4 + 116);
}

TEST_CASE("natnet: 4.1 model definitions carry a size per dataset and the rigid body's marker names") {
  nn::RigidBodyDescription rb1;
  rb1.name = "rb1";
  const std::string small = nn::encode_model_def({{rb1}, {}}, k41);
  CHECK(small.size() == 4 + 40);  // natnet-notes.md §3
  CHECK(le_at<int32_t>(small, 4 + 8) == 28);

  auto md = *nn::decode_model_def(payload(kModelDef), k30);
  md.rigid_bodies[0].marker_names = {"Marker1", "Marker2", "Marker3", "Marker4", "Marker5"};
  const std::string d = nn::encode_model_def(md, k41);
  std::size_t o = 4;
  CHECK(le_at<int32_t>(d, o) == 3);
  o += 4;
  for (const auto& [type, bytes] : {std::pair{1, 9 + 24 + 16 * 5 + 8 * 5}, {0, 9 + 4 + 8 * 5}, {0, 4 + 4 + 11 * 5}}) {
    CHECK(le_at<int32_t>(d, o) == type);
    CHECK(le_at<int32_t>(d, o + 4) == bytes);
    o += 8 + static_cast<std::size_t>(bytes);
  }
  CHECK(o == d.size());
  const auto back = nn::decode_model_def(payload(d), k41);
  REQUIRE(back);
  CHECK(back->rigid_bodies.at(0).marker_names.at(4) == "Marker5");
  CHECK(back->marker_sets.at(1).markers.at(0) == "RaceQuad_1");
  CHECK(nn::encode_model_def(*back, k41) == d);

  // A dataset type this decoder does not know is skipped by its size in 4.1.
  std::string p(payload(d));
  const int32_t camera = 5;
  std::memcpy(p.data() + 4, &camera, 4);
  const auto skipped = nn::decode_model_def(p, k41);
  REQUIRE(skipped);
  CHECK(skipped->rigid_bodies.empty());
  CHECK(skipped->marker_sets.size() == 2);
}

TEST_CASE("natnet: decoders reject every truncation and a section longer than its byte count") {
  auto f = *nn::decode_frame(payload(kFrame), k30);
  const std::string f41 = nn::encode_frame(f, k41);
  auto md = *nn::decode_model_def(payload(kModelDef), k30);
  const std::string m41 = nn::encode_model_def(md, k41);
  for (const auto& [d, v] : {std::pair{kFrame, k30}, {f41, k41}}) {
    const std::string p(payload(d));
    // All but the end-of-data tag, which the decoder does not need.
    for (std::size_t n = 0; n + 4 < p.size(); ++n) CHECK_FALSE(nn::decode_frame(p.substr(0, n), v));
    CHECK(nn::decode_frame(p.substr(0, p.size() - 4), v));
  }
  for (const auto& [d, v] : {std::pair{kModelDef, k30}, {m41, k41}}) {
    const std::string p(payload(d));
    for (std::size_t n = 0; n < p.size(); ++n) CHECK_FALSE(nn::decode_model_def(p.substr(0, n), v));
  }
  CHECK_FALSE(nn::decode_server_info(payload(kServerInfo).substr(0, 263)));

  std::string p(payload(f41));
  const int32_t short_count = 37;  // the rigid-body section says 37 bytes, its body needs 38
  const std::size_t rb_size = 4 + 8 + 8 + 60 + 4;
  REQUIRE(le_at<int32_t>(p, rb_size) == 38);
  std::memcpy(p.data() + rb_size, &short_count, 4);
  CHECK_FALSE(nn::decode_frame(p, k41));
}
