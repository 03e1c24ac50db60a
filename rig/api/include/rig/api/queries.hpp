#pragma once
// The REST API's read side: SQL over the results database, returning JSON (or export text).
// Pure functions of a read-only connection; they run on a ReaderPool thread, never on the I/O
// thread. Every user-supplied value is bound, never spliced into SQL.
//
// Errors: ApiError (HTTP status, message, the offending field) for bad parameters (400) and
// missing resources (404); the route layer turns it into the API's error body.

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/api/export_sink.hpp"
#include "rig/storage/store.hpp"

namespace rig::api {

struct ApiError : std::runtime_error {
  ApiError(int s, const std::string& m, std::string f = "") : std::runtime_error(m), status(s), field(std::move(f)) {}
  int status;
  std::string field;
};

using Query = std::map<std::string, std::string>;

/// Filters: sweep, bench, status, outcome, surface, height (m, ±5 mm), from/to (ISO date or
/// date-time, on created_at), q (free text in the sweep, config and provenance). Pagination:
/// limit (1..500, default 50), cursor (opaque, from next_cursor). Newest first.
nlohmann::json list_runs(storage::Db& db, const Query& q);
/// The run with its points (params, status, metrics, alignment) and the paper-style table
/// summary[method][surface] = {mse, points} (storage::run_summary).
nlohmann::json get_run(storage::Db& db, int64_t run);
/// The run's audit log (commands, operator actions, faults), oldest first; after_id pages.
nlohmann::json run_events(storage::Db& db, int64_t run, const Query& q);
/// Time series of one point for plotting: truth, paper, batrig, batrig_raw, flow, onboard
/// (t, v), and the peak phases A, B and their difference; each decimated by stride to at most
/// max_points (query "max_points", default 5000, 10..100000). Times: seconds from the point start.
nlohmann::json point_series(storage::Db& db, int64_t point, const Query& q);
/// One raw pulse record: IQ, magnitude and phase per sample, and the IQ rate sample_rate_hz
/// (f_op / ODR): sample k of the record (k from first_sample) is k / sample_rate_hz after transmit.
nlohmann::json pulse_record(storage::Db& db, int64_t point, int64_t seq);
/// Export formats: "csv" (one row per estimate, with the point's parameters), "json" (run,
/// points, metrics and estimates), "rslog" (every raw record as a Red Swallow log) or "junit"
/// (a JUnit XML report for a CI server, junit.hpp) or "html" (one static page with the plots). Their content types; ApiError 400 for another.
std::string export_content_type(const std::string& format);
/// Writes the run in `format` to `out` row by row as SQLite returns them (memory: one chunk and
/// one point's metadata, whatever the run's size). ApiError 404 for an unknown run, before
/// anything is written; ExportCancelled from the sink stops it.
void export_run(storage::Db& db, int64_t run, const std::string& format, ExportSink& out);

}  // namespace rig::api
