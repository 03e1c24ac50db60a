#pragma once
// Calibration records in SQLite (schema v5: calibrations, calibration_log). Versions are the
// table's ids; one record per bench is active; activating another (a newer one, or an older one
// to roll back) is logged with who and why.
// Threading: the connection's thread (writes: the storage writer). Errors: storage::SqlError;
// get/activate of an unknown id or another bench's record throw std::out_of_range naming it.

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/storage/store.hpp"

namespace rig::calibration {

/// Stores the record (hash computed here) and returns it with "id" and "hash".
nlohmann::json insert_record(storage::Db& db, nlohmann::json record);
/// Makes `id` the bench's active record.
void activate(storage::Db& db, const std::string& bench, int64_t id, const std::string& who, const std::string& why);
nlohmann::json get_record(storage::Db& db, int64_t id);
/// The bench's active record, if any.
std::optional<nlohmann::json> active_record(storage::Db& db, const std::string& bench);
/// Every record of the bench, newest first, as {"id", "created_at", "source_run", "hash", "active",
/// "activated_at", "activated_by"} plus the headline values; and the activation log.
nlohmann::json list_records(storage::Db& db, const std::string& bench);

}  // namespace rig::calibration
