#pragma once
// The one prepared-statement type for every SQL batrig runs (writer jobs, reader queries,
// migrations). Values are always bound, never spliced into the SQL.
//
// Errors: a statement that fails to prepare, bind or step throws SqlError naming the SQLite
// message and the start of the SQL. Writer jobs and reader queries run inside a catch that turns
// it into a value (storage::Writer records it and reports it to the job's completion; the API
// answers 500), so it never crosses a thread. Not thread-safe: a statement belongs to the
// connection's thread.

#include <cstdint>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

struct sqlite3;
struct sqlite3_stmt;

namespace rig::storage {

class Db;

struct SqlError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A bindable value: NULL, integer, real or text. Non-finite reals bind as NULL.
using SqlValue = std::variant<std::monostate, int64_t, double, std::string>;

class Statement {
 public:
  Statement(Db& db, const std::string& sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int i, int64_t v);
  Statement& bind(int i, int v) { return bind(i, static_cast<int64_t>(v)); }
  Statement& bind(int i, double v);
  Statement& bind(int i, const std::string& v);
  Statement& bind(int i, const char* v) { return bind(i, std::string(v)); }
  Statement& bind(int i, const SqlValue& v);
  Statement& bind_null(int i);
  Statement& bind_blob(int i, const void* p, std::size_t n);
  /// Binds vs[0] to ?1, vs[1] to ?2, …
  Statement& bind_all(const std::vector<SqlValue>& vs);

  /// Next row: true while there is one. Throws SqlError on failure.
  bool step();
  /// Executes a statement that returns no rows, then resets it for the next bind (bindings
  /// are overwritten by the next bind calls).
  void run();
  void reset();

  int columns() const;
  bool is_null(int i) const;
  int64_t integer(int i) const;
  double num(int i) const;  ///< NaN for NULL
  std::string text(int i) const;
  std::string blob(int i) const;
  nlohmann::json col(int i) const;  ///< typed: number, string or null
  nlohmann::json row() const;       ///< the row as an object keyed by column name

 private:
  [[noreturn]] void fail(const char* what) const;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* st_ = nullptr;
  std::string sql_;
};

/// A TEXT column that holds JSON (as query_rows returns it), parsed; null when it is not JSON (a
/// hand-edited row), never a "discarded" value. A value that is not a string is returned as is.
nlohmann::json json_or_null(const nlohmann::json& v);

/// Every row of a query as JSON objects.
nlohmann::json query_rows(Db& db, const std::string& sql, const std::vector<SqlValue>& args = {});

}  // namespace rig::storage
