// Results storage: schema creation and versioning, WAL readers alongside the writer thread, and
// the crash guarantee: a point whose transaction never committed leaves no rows (the process is
// killed with _exit in a child, like kill -9), committed points stay, integrity_check passes.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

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
