#pragma once
// The files written next to a run when a job's run ends, for a CI server or a technician:
// DIR/run-ID/junit.xml (api/src/junit.hpp: a suite per surface and height, a case per point ×
// method) and DIR/run-ID/report.html (api/src/html_report.hpp: one static page with the plots). Each file is written as NAME.part and renamed, so a reader never sees half of one.
//
// Threading: write_run_reports() queues the work on a reader thread (the run's rows and the file
// writes stay off the I/O thread) and calls `done` on the I/O thread with
//   {"outcome", "status", "counts": {"points", "done", "failed", "invalid"}, "summary",
//    "reports": {"junit": PATH, "html": PATH}}
// or {"error": TEXT} when the run cannot be read or a file cannot be written (the directory is
// named). Blocking: never on the caller's thread.

#include <cstdint>
#include <filesystem>
#include <functional>

#include <boost/asio/io_context.hpp>
#include <nlohmann/json.hpp>

#include "rig/storage/reader_pool.hpp"

namespace rig::api {

void write_run_reports(boost::asio::io_context& io, storage::ReaderPool& readers, int64_t run,
                       const std::filesystem::path& dir, std::function<void(nlohmann::json)> done);

/// The same, synchronously on the caller's connection (the reader thread's body; tests).
nlohmann::json write_run_reports(storage::Db& db, int64_t run, const std::filesystem::path& dir);

}  // namespace rig::api
