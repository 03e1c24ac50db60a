// Streamed exports: a run of a million estimate rows leaves rigd's memory bounded (peak RSS read
// from /proc), the files are whole (CSV rows counted, JSON parsed by a SAX counter), the streamed
// JSON is byte for byte the document dumped whole, and a client that goes away frees its slot.
#include <atomic>
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <thread>

#include "child_process.hpp"
#include "rig/api/queries.hpp"
#include "rig/http/client.hpp"
#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"
#include "rigd_process.hpp"
#include "shell.hpp"

namespace fs = std::filesystem;

namespace {

constexpr int kPoints = 4;

/// A finished run (id 1) of kPoints done points with `per_point` estimates each.
std::string make_db(int per_point) {
  const std::string path = rig::test::temp_db();
  auto db = rig::storage::Db::open(path, false);
  REQUIRE(db);
  REQUIRE(rig::storage::migrate(**db));
  auto& d = **db;
  REQUIRE(
      d.exec("INSERT INTO runs (id, created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, "
             "status, outcome, finished_at) VALUES (1, '2026-12-18T10:00:00Z', 'big', '{}', 'sim', '{}', '{}', "
             "'finished', 'pass', '2026-12-18T11:00:00Z')"));
  for (int p = 0; p < kPoints; ++p) {
    const std::string surface = p % 2 ? "carpet, wool" : "table";  // a comma: CSV must quote it
    REQUIRE(d.exec("INSERT INTO points (id, run_id, idx, params_json, status, outcome) VALUES (" +
                   std::to_string(p + 1) + ", 1, " + std::to_string(p) + ", '{\"surface\": \"" + surface +
                   "\", \"height_m\": 0.4, \"speed_mps\": 0.6, \"thrust\": 0.6, \"repeat\": 0}', 'done', 'pass')"));
  }
  REQUIRE(
      d.exec("INSERT INTO estimates (point_id, seq, t, v_paper, v_raw, v, coherence, snr_db, height_m, reject, "
             "paper_reject, v_truth) "
             "WITH RECURSIVE n(x) AS (SELECT 0 UNION ALL SELECT x + 1 FROM n WHERE x < " +
             std::to_string(per_point - 1) +
             ") SELECT p.id, x, x * 0.0087, 0.61 + x * 1e-7, 0.6, 0.6 - x * 1e-8, 0.93, 21.5, 0.4, "
             "CASE WHEN x % 97 = 0 THEN 'low_snr' END, NULL, 0.6 FROM points p, n"));
  return path;
}

struct Peak {
  double rss_mb = 0, hwm_mb = 0;
};
Peak memory_of(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  Peak p;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmRSS:", 0) == 0) p.rss_mb = std::stod(line.substr(6)) / 1024;
    if (line.rfind("VmHWM:", 0) == 0) p.hwm_mb = std::stod(line.substr(6)) / 1024;
  }
  return p;
}

/// Counts the "seq" keys of a JSON document read from a file, validating it, without a DOM.
struct SeqCounter : nlohmann::json_sax<nlohmann::json> {
  std::size_t seqs = 0;
  bool key(string_t& k) override {
    seqs += k == "seq";
    return true;
  }
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return true; }
  bool end_object() override { return true; }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }
};

}  // namespace

TEST_CASE("a run of a million rows exports as CSV and JSON with rigd's memory bounded") {
  const int per_point = 250'000;
  const std::string db = make_db(per_point);
  rig::test::Rigd d({"--serve", "--db", db});
  const Peak before = memory_of(d.pid());
  const fs::path dir = fs::path(db).parent_path();

  const auto [csv_code, csv_out] = d.rigctl("export 1 --format csv -o " + (dir / "big.csv").string());
  INFO(csv_out);
  REQUIRE(csv_code == 0);
  CHECK_FALSE(fs::exists(dir / "big.csv.part"));
  std::ifstream csv(dir / "big.csv");
  std::size_t lines = 0, quoted = 0;
  std::string line, last;
  for (; std::getline(csv, line); ++lines) {
    quoted += line.find("\"carpet, wool\"") != std::string::npos;
    last = line;
  }
  CHECK(lines == 1 + static_cast<std::size_t>(kPoints) * per_point);
  CHECK(quoted == static_cast<std::size_t>(per_point) * 2);
  CHECK(last.rfind("1,3,\"carpet, wool\",", 0) == 0);
  CHECK(last.back() == '\r');  // RFC 4180: CRLF, the whole last record arrived

  rig::http::Url u;
  u.port = static_cast<uint16_t>(d.port());
  std::ofstream json_file(dir / "big.json", std::ios::binary);
  std::size_t json_bytes = 0;
  const auto r = rig::http::download(u, "/api/v1/runs/1/export?format=json", {}, [&](std::string_view b) {
    json_file.write(b.data(), static_cast<std::streamsize>(b.size()));
    json_bytes += b.size();
    return true;
  });
  json_file.close();
  REQUIRE(r);
  REQUIRE(r->status == 200);
  CHECK(r->headers.at("transfer-encoding") == "chunked");
  SeqCounter counter;
  std::ifstream json_in(dir / "big.json", std::ios::binary);
  CHECK(nlohmann::json::sax_parse(json_in, &counter));
  CHECK(counter.seqs == static_cast<std::size_t>(kPoints) * per_point);

  const Peak after = memory_of(d.pid());
  WARN("rigd RSS " << before.rss_mb << " MB before, peak " << after.hwm_mb << " MB over exports of "
                   << kPoints * per_point << " rows (CSV " << fs::file_size(dir / "big.csv") / 1e6 << " MB, JSON "
                   << json_bytes / 1e6 << " MB)");
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // A sanitized rigd's resident set is its shadow memory and quarantine: the bound is the
  // Release build's (scripts/test runs this test there too).
#else
  CHECK(after.hwm_mb < 100);
#endif
  fs::remove_all(dir);
}

TEST_CASE("the streamed JSON export is the document dumped whole and an unknown run is a 404") {
  const std::string db_path = make_db(300);  // several 64 KiB chunks
  auto db = rig::storage::Db::open(db_path, true);
  REQUIRE(db);
  auto whole = rig::api::get_run(**db, 1);
  for (auto& p : whole["points"]) {
    p["estimates"] = rig::storage::query_rows(**db,
                                              "SELECT seq, t, v_truth, v_paper, v_raw, v, coherence, snr_db, height_m, "
                                              "reject, paper_reject, phase_a, phase_b FROM estimates WHERE point_id = "
                                              "? ORDER BY t",
                                              {p["id"].get<int64_t>()});
  }
  rig::api::StringSink streamed;
  rig::api::export_run(**db, 1, "json", streamed);
  CHECK(streamed.text.size() > 2 * rig::api::ExportSink::kChunkBytes);
  CHECK(streamed.text == whole.dump());

  rig::api::StringSink none;
  CHECK_THROWS_AS(rig::api::export_run(**db, 2, "csv", none), rig::api::ApiError);
  CHECK(none.text.empty());
}

TEST_CASE("clients that go away mid-export free their slots and a later export is whole") {
  const std::string db = make_db(50'000);  // 18 MB: more than the socket buffers hold
  rig::test::Rigd d({"--serve", "--db", db});
  rig::http::Url u;
  u.port = static_cast<uint16_t>(d.port());
  for (int i = 0; i < 3; ++i) {  // more than ExportStreams::kMaxRunning
    std::size_t got = 0;
    const auto r = rig::http::download(u, "/api/v1/runs/1/export?format=csv", {}, [&](std::string_view b) {
      got += b.size();
      return false;  // hang up after the first bytes
    });
    REQUIRE(r);
    CHECK(r->status == 200);
    CHECK(got > 0);
    // rigd logs an export's end once its slot is free.
    REQUIRE(d.read_until("export " + std::to_string(i + 1) + " (run 1 as csv) cancelled", 30));
  }
  std::size_t lines = 0;
  const auto full = rig::http::download(u, "/api/v1/runs/1/export?format=csv", {}, [&](std::string_view b) {
    lines += static_cast<std::size_t>(std::count(b.begin(), b.end(), '\n'));
    return true;
  });
  REQUIRE(full);
  CHECK(full->status == 200);
  CHECK(lines == 1 + static_cast<std::size_t>(kPoints) * 50'000);
  const auto missing =
      rig::http::download(u, "/api/v1/runs/9/export?format=csv", {}, [](std::string_view) { return true; });
  REQUIRE(missing);
  CHECK(missing->status == 404);
  CHECK_THAT(missing->body, Catch::Contains("run"));
}

TEST_CASE("a run as JUnit XML: a suite per surface and height and failures errors and skips as the points ended") {
  const std::string db_path = make_db(10);
  {
    auto rw = rig::storage::Db::open(db_path, false);
    REQUIRE(rw);
    auto& d = **rw;
    // Point 0 passes, point 1 misses the MSE limit, point 2 is invalid, point 3 failed on a device.
    REQUIRE(
        d.exec("UPDATE runs SET sweep_json = '{\"limits\": {\"batrig\": {\"mse\": {\"pass\": 0.01, \"marginal\": "
               "0.05}}}}' WHERE id = 1"));
    REQUIRE(d.exec("UPDATE points SET started_at = '2026-12-18T10:00:00Z', finished_at = '2026-12-18T10:00:08Z'"));
    REQUIRE(
        d.exec("INSERT INTO metrics (point_id, method, n, rejected, mse, rmse, bias, std, mse_all, shift_s, verdict) "
               "VALUES (1, 'batrig', 200, 4, 0.0004, 0.02, 0.001, 0.02, 0.0004, 0, 'pass'), "
               "(1, 'flow', 290, 0, 0.04, 0.2, 0.01, 0.2, 0.04, 0, ''), "
               "(2, 'batrig', 180, 30, 0.07, 0.26, 0.05, 0.25, 0.07, 0, 'fail')"));
    REQUIRE(
        d.exec("UPDATE points SET status = 'invalid', outcome = NULL, reason = 'simulator fell behind <0.3 s>' "
               "WHERE idx = 2"));
    REQUIRE(
        d.exec("UPDATE points SET status = 'failed', outcome = NULL, reason = 'stand: no reply within 2 s' "
               "WHERE idx = 3"));
  }
  auto db = rig::storage::Db::open(db_path, true);
  REQUIRE(db);
  rig::api::StringSink x;
  rig::api::export_run(**db, 1, "junit", x);
  const std::string& r = x.text;
  INFO(r);
  CHECK(r.rfind("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"run 1: big on sim\"", 0) == 0);
  CHECK_THAT(r, Catch::Contains("tests=\"5\" failures=\"1\" errors=\"1\" time="));
  CHECK_THAT(r,
             Catch::Contains("<testsuite name=\"table 0.40 m\" tests=\"3\" failures=\"0\" errors=\"0\" skipped=\"1\""));
  CHECK_THAT(r, Catch::Contains("<testsuite name=\"carpet, wool 0.40 m\" tests=\"2\" failures=\"1\" errors=\"1\""));
  CHECK_THAT(r, Catch::Contains("name=\"point 0 (0.60 m/s, thrust 0.60, repeat 0) batrig\" time=\"4.000\""));
  CHECK_THAT(r, Catch::Contains("<system-out>bias=0.001\nmse=0.0004\n"));
  CHECK_THAT(r, Catch::Contains("<property name=\"surface\" value=\"carpet, wool\"/>"));
  CHECK_THAT(r, Catch::Contains("<failure type=\"limit\" message=\"batrig graded fail: MSE 0.07 (m/s)^2, 30 of 210 "
                                "pairs rejected (limits: mse pass 0.01, marginal 0.05)\"/>"));
  CHECK_THAT(r, Catch::Contains("<skipped message=\"invalid: simulator fell behind &lt;0.3 s&gt;\"/>"));
  CHECK_THAT(r, Catch::Contains("<error type=\"device\" message=\"stand: no reply within 2 s\"/>"));
  // Valid against the strict schema Jenkins' xUnit plugin checks (protocols/junit.xsd).
  const std::string file = fs::path(db_path).parent_path() / "run.xml";
  std::ofstream(file) << r;
  const auto [lint, lint_out] =
      rig::test::sh("xmllint --noout --schema " RIG_SOURCE_DIR "/protocols/junit.xsd " + file);
  INFO(lint_out);
  CHECK(lint == 0);
  // The same run as one static HTML page: its table, a section per point; polyglot markup, so an
  // XML parser checks that every element is closed and every entity escaped.
  rig::api::StringSink page;
  rig::api::export_run(**db, 1, "html", page);
  CHECK_THAT(page.text, Catch::StartsWith("<!DOCTYPE html>") && Catch::Contains("<h1>Run 1: big on sim</h1>"));
  CHECK_THAT(page.text, Catch::Contains("simulator fell behind &lt;0.3 s&gt;"));
  const std::string html = fs::path(db_path).parent_path() / "run.html";
  std::ofstream(html) << page.text;
  CHECK(rig::test::sh("xmllint --noout " + html).first == 0);
  // The schema is strict where CI servers are: properties inside a testcase are refused.
  std::ofstream(file) << "<testsuites><testsuite tests=\"1\"><testcase name=\"x\"><properties/></testcase>"
                         "</testsuite></testsuites>";
  CHECK(rig::test::sh("xmllint --noout --schema " RIG_SOURCE_DIR "/protocols/junit.xsd " + file).first != 0);
}
