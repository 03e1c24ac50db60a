// Results storage: schema creation and versioning, WAL readers alongside the writer thread, and
// the crash guarantee: a point whose transaction never committed leaves no rows (the process is
// killed with _exit in a child, like kill -9), committed points stay, integrity_check passes.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <optional>

#include "rig/storage/run_writer.hpp"
#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"

using namespace rig::storage;

namespace {
// A fresh database path; the database and its -wal/-shm files go when the test ends.
struct TempDb {
  std::string path;
  TempDb() {
    char t[] = "/tmp/batrig-db-XXXXXX";
    const int fd = ::mkstemp(t);
    ::close(fd);
    std::filesystem::remove(t);
    path = std::string(t) + ".sqlite";
  }
  ~TempDb() {
    for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(path + s);
  }
};
// The first row of a one-row query.
std::unique_ptr<Statement> scalar(Db& db, const std::string& sql) {
  auto q = std::make_unique<Statement>(db, sql);
  REQUIRE(q->step());
  return q;
}
int count(Db& db, const std::string& table) {
  int n = -1;
  Statement q(db, "SELECT COUNT(*) FROM " + table);
  if (q.step()) n = static_cast<int>(q.integer(0));
  return n;
}
void insert_point(Db& db, int idx, bool commit) {
  db.exec("BEGIN");
  db.exec("INSERT INTO points(run_id, idx, params_json, status) VALUES (1, " + std::to_string(idx) + ", '{}', 'done')");
  const std::string point = std::to_string(db.last_insert_id());
  for (int k = 0; k < 50; ++k) {
    REQUIRE(db.exec("INSERT INTO pulses VALUES (" + point + ", " + std::to_string(k) +
                    ", 0, 1, 0, 0.0, 0, x'0102030405060708')"));
  }
  if (commit) db.exec("COMMIT");
}
}  // namespace

TEST_CASE("the schema is created at the current version and a newer one is refused") {
  const TempDb tmp;
  const std::string& path = tmp.path;
  {
    auto w = Writer::open(path);
    REQUIRE(w);
  }
  auto db = Db::open(path, false);
  REQUIRE(db);
  int v = 0;
  v = static_cast<int>(scalar(**db, "PRAGMA user_version")->integer(0));
  CHECK(v == kSchemaVersion);
  std::string mode;
  mode = scalar(**db, "PRAGMA journal_mode")->text(0);
  CHECK(mode == "wal");
  (*db)->exec("PRAGMA user_version = 99");
  auto again = Writer::open(path);
  REQUIRE_FALSE(again);
  CHECK_THAT(again.error().message, Catch::Contains("newer than this rigd"));
  std::filesystem::remove(path);
}

TEST_CASE("readers see committed points while the writer works, a killed writer loses only its open point") {
  const TempDb tmp;
  const std::string& path = tmp.path;
  {
    auto w = Writer::open(path);
    REQUIRE(w);
    (*w)->post([](Db& db) {
      db.exec(
          "INSERT INTO runs(created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, status) "
          "VALUES ('now', 'demo', '{}', 'sim', '{}', '{}', 'running')");
      insert_point(db, 0, true);
    });
    (*w)->flush();
    auto r = Db::open(path, true);
    REQUIRE(r);
    CHECK(count(**r, "pulses") == 50);
  }
  // A child process opens the writer, starts point 1, and dies before committing.
  const pid_t pid = ::fork();
  if (pid == 0) {
    auto w = Writer::open(path);
    (*w)->post([](Db& db) { insert_point(db, 1, false); });
    (*w)->flush();
    ::_exit(0);  // no destructors, no COMMIT: as kill -9
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  REQUIRE(WIFEXITED(status));
  auto db = Db::open(path, false);
  REQUIRE(db);
  CHECK(count(**db, "points") == 1);
  CHECK(count(**db, "pulses") == 50);
  std::string check;
  check = scalar(**db, "PRAGMA integrity_check")->text(0);
  CHECK(check == "ok");
  std::filesystem::remove(path);
}

TEST_CASE("RunWriter: a row that fails rolls its point back and the commit reports why") {
  const TempDb tmp;
  auto w = Writer::open(tmp.path);
  REQUIRE(w);
  RunWriter rw(**w);
  rig::sweep::Sweep sw;
  sw.name = "demo";
  rig::sweep::Bench bench;
  bench.id = "sim";
  int64_t run = 0;
  rw.open_run(sw, bench, nlohmann::json::object(), false, [&](rig::Result<RunInfo> r) {
    REQUIRE(r);
    run = r->id;
  });
  (*w)->flush();
  REQUIRE(run > 0);
  auto record = [] {
    rig::devices::KitRecord k;
    k.record.iq.resize(4);
    return k;
  };
  rig::sweep::PointSpec p;
  p.surface = "table";
  // Point 0: the disk "fills up" while pulses stream in.
  (*w)->post([](Db& db) {
    REQUIRE(db.exec("CREATE TRIGGER full BEFORE INSERT ON pulses BEGIN SELECT RAISE(ABORT, 'disk full (test)'); END"));
  });
  rw.begin_point(run, p);
  rw.pulse(0, record());
  rw.pulse(1, record());
  std::optional<rig::Status> outcome;
  rw.commit_point(run, p, "done", "", nullptr, [&](rig::Status s) { outcome = s; });
  (*w)->flush();
  REQUIRE(outcome);
  REQUIRE_FALSE(*outcome);
  CHECK_THAT(outcome->error().message, Catch::Contains("disk full (test)") && Catch::Contains("rolled back"));
  CHECK(count(**Db::open(tmp.path, true), "points") == 0);
  // Point 1, with the disk back: stored, and nothing of point 0 leaks into it.
  (*w)->post([](Db& db) { REQUIRE(db.exec("DROP TRIGGER full")); });
  p.index = 1;
  rw.begin_point(run, p);
  rw.pulse(0, record());
  outcome.reset();
  rw.commit_point(run, p, "done", "", nullptr, [&](rig::Status s) { outcome = s; });
  (*w)->flush();
  REQUIRE(outcome);
  CHECK(*outcome);
  auto r = Db::open(tmp.path, true);
  CHECK(count(**r, "points") == 1);
  CHECK(count(**r, "pulses") == 1);
}

TEST_CASE("RunWriter: the run's measured f_op per sensor is stored in columns") {
  const TempDb tmp;
  auto w = Writer::open(tmp.path);
  REQUIRE(w);
  RunWriter rw(**w);
  int64_t run = 0;
  rw.open_run({}, {}, nlohmann::json::object(), false, [&](rig::Result<RunInfo> r) { run = r ? r->id : -1; });
  (*w)->flush();
  REQUIRE(run == 1);
  rw.record_sensors(run, {{0, 87600}, {1, 87420}});
  (*w)->flush();
  CHECK((*w)->failed_jobs() == 0);
  auto r = Db::open(tmp.path, true);
  auto q = scalar(**r, "SELECT group_concat(sensor_id || ':' || fop_hz) FROM run_sensors WHERE run_id = 1");
  CHECK(q->text(0) == "0:87600,1:87420");
}

TEST_CASE("a run's outcome is the worst of its stored points whichever process recorded them") {
  const TempDb tmp;
  auto db = Db::open(tmp.path, false);
  REQUIRE(db);
  REQUIRE(migrate(**db));
  Db& d = **db;
  d.exec(
      "INSERT INTO runs(id, created_at, sweep_name, sweep_json, bench_id, config_json, provenance_json, status) "
      "VALUES (1, '', 'paper', '{}', 'b', '{}', '{}', 'running')");
  auto point = [&](int idx, const std::string& status, const std::string& outcome) {
    Statement(d, "INSERT INTO points(run_id, idx, params_json, status, outcome) VALUES (1, ?, '{}', ?, ?)")
        .bind(1, static_cast<int64_t>(idx))
        .bind(2, status)
        .bind(3, outcome)
        .run();
  };
  point(0, "done", "pass");
  CHECK(run_outcome(d, 1, "finished") == "pass");
  CHECK(run_outcome(d, 1, "aborted") == "fail");  // not every point ran
  point(1, "done", "marginal");                   // e.g. committed before a kill -9
  CHECK(run_outcome(d, 1, "finished") == "marginal");
  point(2, "skipped", "");
  CHECK(run_outcome(d, 1, "finished") == "marginal");
  point(3, "invalid", "");  // recorded, not graded: the run cannot be called a pass
  CHECK(run_outcome(d, 1, "finished") == "fail");
  d.exec("DELETE FROM points WHERE idx = 3");
  point(3, "done", "fail");
  CHECK(run_outcome(d, 1, "finished") == "fail");
  d.exec("DELETE FROM points WHERE idx = 3");
  point(3, "failed", "");
  CHECK(run_outcome(d, 1, "finished") == "fail");
}
