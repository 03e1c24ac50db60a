#include "rig/storage/statement.hpp"

#include <sqlite3.h>

#include <cmath>

#include "rig/storage/store.hpp"

namespace rig::storage {

Statement::Statement(Db& db, const std::string& sql) : db_(db.handle()), sql_(sql) {
  if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK) fail("prepare");
}

Statement::~Statement() {
  sqlite3_finalize(st_);
}

void Statement::fail(const char* what) const {
  throw SqlError(std::string("sqlite ") + what + ": " + sqlite3_errmsg(db_) + " (in \"" + sql_.substr(0, 60) +
                 (sql_.size() > 60 ? "…" : "") + "\")");
}

Statement& Statement::bind(int i, int64_t v) {
  if (sqlite3_bind_int64(st_, i, v) != SQLITE_OK) fail("bind");
  return *this;
}

Statement& Statement::bind(int i, double v) {
  if (!std::isfinite(v)) return bind_null(i);
  if (sqlite3_bind_double(st_, i, v) != SQLITE_OK) fail("bind");
  return *this;
}

Statement& Statement::bind(int i, const std::string& v) {
  if (sqlite3_bind_text(st_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT) != SQLITE_OK) fail("bind");
  return *this;
}

Statement& Statement::bind(int i, const SqlValue& v) {
  if (const auto* n = std::get_if<int64_t>(&v)) return bind(i, *n);
  if (const auto* d = std::get_if<double>(&v)) return bind(i, *d);
  if (const auto* s = std::get_if<std::string>(&v)) return bind(i, *s);
  return bind_null(i);
}

Statement& Statement::bind_null(int i) {
  if (sqlite3_bind_null(st_, i) != SQLITE_OK) fail("bind");
  return *this;
}

Statement& Statement::bind_blob(int i, const void* p, std::size_t n) {
  if (sqlite3_bind_blob(st_, i, p, static_cast<int>(n), SQLITE_TRANSIENT) != SQLITE_OK) fail("bind");
  return *this;
}

Statement& Statement::bind_all(const std::vector<SqlValue>& vs) {
  for (std::size_t i = 0; i < vs.size(); ++i) bind(static_cast<int>(i + 1), vs[i]);
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(st_);
  if (rc == SQLITE_ROW) return true;
  if (rc != SQLITE_DONE) fail("step");
  return false;
}

void Statement::run() {
  const int rc = sqlite3_step(st_);
  if (rc != SQLITE_DONE && rc != SQLITE_ROW) {
    sqlite3_reset(st_);
    fail("step");
  }
  sqlite3_reset(st_);
}

void Statement::reset() {
  sqlite3_reset(st_);
}

int Statement::columns() const {
  return sqlite3_column_count(st_);
}
bool Statement::is_null(int i) const {
  return sqlite3_column_type(st_, i) == SQLITE_NULL;
}
int64_t Statement::integer(int i) const {
  return sqlite3_column_int64(st_, i);
}
double Statement::num(int i) const {
  return is_null(i) ? NAN : sqlite3_column_double(st_, i);
}
std::string Statement::text(int i) const {
  const auto* p = sqlite3_column_text(st_, i);
  return p ? reinterpret_cast<const char*>(p) : "";
}
std::string Statement::blob(int i) const {
  const void* p = sqlite3_column_blob(st_, i);
  return p ? std::string(static_cast<const char*>(p), static_cast<std::size_t>(sqlite3_column_bytes(st_, i))) : "";
}

nlohmann::json Statement::col(int i) const {
  switch (sqlite3_column_type(st_, i)) {
    case SQLITE_INTEGER:
      return sqlite3_column_int64(st_, i);
    case SQLITE_FLOAT:
      return sqlite3_column_double(st_, i);
    case SQLITE_TEXT:
      return text(i);
    default:
      return nullptr;
  }
}

nlohmann::json Statement::row() const {
  nlohmann::json o = nlohmann::json::object();
  for (int i = 0; i < columns(); ++i) o[sqlite3_column_name(st_, i)] = col(i);
  return o;
}

nlohmann::json query_rows(Db& db, const std::string& sql, const std::vector<SqlValue>& args) {
  Statement q(db, sql);
  q.bind_all(args);
  nlohmann::json out = nlohmann::json::array();
  while (q.step()) out.push_back(q.row());
  return out;
}

nlohmann::json json_or_null(const nlohmann::json& v) {
  if (!v.is_string()) return v;
  auto j = nlohmann::json::parse(v.get<std::string>(), nullptr, false);
  return j.is_discarded() ? nlohmann::json(nullptr) : j;
}

}  // namespace rig::storage
