#pragma once
// Query-parameter checks and row helpers shared by the API's read side (queries.cpp,
// point_queries.cpp, export.cpp). Reader threads only. Errors: ApiError 400 naming the parameter,
// 404 for an unknown run.

#include <cstdint>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/api/queries.hpp"
#include "rig/storage/statement.hpp"

namespace rig::api {

/// An integer query parameter in [lo, hi], `def` when absent.
int64_t to_int(const Query& q, const std::string& key, int64_t def, int64_t lo, int64_t hi);
/// A finite number.
double to_num(const std::string& key, const std::string& s);
/// Refuses parameters outside `allowed`, naming them.
void only(const Query& q, const std::set<std::string>& allowed);
/// The run's row with its JSON columns parsed; 404 when there is no such run.
nlohmann::json run_row(storage::Db& db, int64_t run);
/// 2026-12-01, 2026-12-01T10:00 or 2026-12-01T10:00:00Z.
bool is_iso_date(const std::string& s);

}  // namespace rig::api
