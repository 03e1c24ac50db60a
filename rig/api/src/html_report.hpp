#pragma once
// A run as one static HTML page, for a technician or a CI server's artefacts: the run's status,
// outcome, provenance and calibration, the paper's MSE table per method and surface, and per
// point its parameters, metrics per method and the scored velocity series over time as an inline
// SVG (truth, paper, batrig, flow, onboard; at most 400 samples each). No script, no external
// file: it opens from disk. Reads the run's rows on the caller's connection (a reader thread).
// Errors: ApiError 404 for an unknown run.

#include <cstdint>
#include <string>

#include "rig/storage/store.hpp"

namespace rig::api {

std::string html_report(storage::Db& db, int64_t run);

}  // namespace rig::api
