#pragma once
// Rig health from numeric drift (docs/health.md): a run's metrics compared with a baseline run's,
// per method × surface × height, as ratios with a confidence interval from the run-to-run spread.
//
// Samples: one value per point (repeats give several per cell). A metric's verdict rests on the
// pooled log ratio over the cells both runs have: its mean, and a standard error from the spread
// of the cells' log ratios (so surfaces and heights act as repeats of the comparison) or, for a
// single cell, from the repeats within it; a Student t interval at 95 %. A metric is "degraded"
// when the whole interval lies beyond its degrade ratio in the worse direction, "quarantine" when
// beyond its quarantine ratio: a bare threshold on one noisy number never decides.
// Pure; any thread.

#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "rig/storage/store.hpp"

namespace rig::health {

/// (metric, method or device, surface, height in mm): e.g. ("abs_bias", "batrig", "carpet", 400).
using CellKey = std::tuple<std::string, std::string, std::string, int>;
using Samples = std::map<CellKey, std::vector<double>>;

struct MetricRule {
  bool higher_is_worse = true;
  double floor = 0;       ///< values below count as this (a ratio of two near-zero figures is noise)
  double degrade = 2;     ///< ratio (worse/better) whose exceedance with confidence degrades
  double quarantine = 5;  ///< ... and quarantines
  bool judged = true;     ///< false: reported and plotted, never changes the health
};

/// The rule per metric name: mse, abs_bias, std, rejection_rate (per method), residual_rms_s (per
/// device; not judged: a busy host moves it as much as the rig), pair_rate, squal.
const std::map<std::string, MetricRule>& rules();

/// Every judged figure of a stored run's graded points (status 'done').
Samples collect_samples(storage::Db& db, int64_t run);

enum class Level { kOk, kDegraded, kQuarantine };
const char* to_string(Level l);

struct MetricJudgement {
  std::string metric, subject;  ///< e.g. "abs_bias", "batrig"
  double ratio = 1;             ///< pooled, worse direction > 1
  double lo = 1, hi = 1;        ///< its 95 % interval
  std::size_t cells = 0;
  double baseline = 0, value = 0;  ///< mean over the cells, in the metric's unit
  /// Where the metric counts as degraded / quarantined, in its unit: the baseline (at least the
  /// rule's floor) times or divided by the rule's ratios (the page's baseline band).
  double degrade_limit = 0, quarantine_limit = 0;
  Level level = Level::kOk;
  bool judged = true;
  nlohmann::json to_json() const;
};

struct Judgement {
  Level level = Level::kOk;  ///< the worst judged metric's
  std::vector<MetricJudgement> metrics;
  std::vector<std::string> moved;  ///< "abs_bias batrig x3.40 [2.60, 4.40] (degraded)": each judged metric not ok
  nlohmann::json to_json() const;
};

Judgement judge(const Samples& run, const Samples& baseline);

}  // namespace rig::health
