#include "rig/health/judge.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>

namespace rig::health {
namespace {

// Two-sided 95 % Student t quantiles by degrees of freedom (1..10); beyond, 1.96 + 2.5/dof.
double t95(std::size_t dof) {
  static constexpr double kT[] = {0, 12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228};
  return dof <= 10 ? kT[dof] : 1.96 + 2.5 / static_cast<double>(dof);
}

double mean(const std::vector<double>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

double sd(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / (v.size() - 1));
}

// The standard error of one cell's log ratio from its repeats (delta method), or nothing.
std::optional<double> cell_se(const std::vector<double>& a, const std::vector<double>& b, double floor) {
  if (a.size() < 2 || b.size() < 2) return std::nullopt;
  const double ma = std::max(mean(a), floor), mb = std::max(mean(b), floor);
  const double va = sd(a) / ma, vb = sd(b) / mb;
  return std::sqrt(va * va / a.size() + vb * vb / b.size());
}

// A single cell without repeats: the spread a point of the demo sweep shows from run to run on the
// simulated bench (docs/health.md §3) stands in; wide on purpose.
constexpr double kSingleCellSe = 0.35;
// Cells that agree to the last digit (a deterministic simulator) must not give an interval of zero.
constexpr double kMinSe = 0.05;

MetricJudgement judge_metric(
    const std::string& metric, const std::string& subject, const MetricRule& rule,
    const std::vector<std::pair<const std::vector<double>*, const std::vector<double>*>>& cells) {
  MetricJudgement m;
  m.metric = metric;
  m.subject = subject;
  m.judged = rule.judged;
  m.cells = cells.size();
  std::vector<double> logs;
  double base = 0, value = 0;
  for (const auto& [r, b] : cells) {
    const double mr = mean(*r), mb = mean(*b);
    value += mr / cells.size();
    base += mb / cells.size();
    const double lr = std::log(std::max(mr, rule.floor) / std::max(mb, rule.floor));
    logs.push_back(rule.higher_is_worse ? lr : -lr);
  }
  m.baseline = base;
  m.value = value;
  const double b = std::max(base, rule.floor);
  m.degrade_limit = rule.higher_is_worse ? b * rule.degrade : b / rule.degrade;
  m.quarantine_limit = rule.higher_is_worse ? b * rule.quarantine : b / rule.quarantine;
  const double l = mean(logs);
  double se = kSingleCellSe;
  std::size_t dof = 4;  // kSingleCellSe stands for a spread measured over several runs
  if (logs.size() >= 2) {
    se = sd(logs) / std::sqrt(static_cast<double>(logs.size()));
    dof = logs.size() - 1;
  } else if (auto s = cell_se(*cells[0].first, *cells[0].second, rule.floor)) {
    se = *s;
    dof = std::min(cells[0].first->size(), cells[0].second->size()) - 1;
  }
  se = std::max(se, kMinSe);
  const double t = t95(dof);
  m.ratio = std::exp(l);
  m.lo = std::exp(l - t * se);
  m.hi = std::exp(l + t * se);
  if (m.lo > rule.quarantine)
    m.level = Level::kQuarantine;
  else if (m.lo > rule.degrade)
    m.level = Level::kDegraded;
  return m;
}

}  // namespace

const std::map<std::string, MetricRule>& rules() {
  static const std::map<std::string, MetricRule> r = {
      {"mse", {true, 1e-4, 2.0, 5.0, true}},
      {"abs_bias", {true, 0.01, 2.0, 6.0, true}},
      {"std", {true, 0.01, 1.5, 3.0, true}},
      {"rejection_rate", {true, 0.02, 2.0, 5.0, true}},
      {"pair_rate", {false, 1.0, 1.25, 2.0, true}},
      {"squal", {false, 1.0, 1.25, 2.0, true}},
      {"residual_rms_s", {true, 1e-4, 2.0, 5.0, false}},
  };
  return r;
}

const char* to_string(Level l) {
  switch (l) {
    case Level::kOk:
      return "ok";
    case Level::kDegraded:
      return "degraded";
    case Level::kQuarantine:
      return "quarantine";
  }
  return "?";
}

nlohmann::json MetricJudgement::to_json() const {
  return {{"metric", metric},
          {"subject", subject},
          {"ratio", ratio},
          {"lo", lo},
          {"hi", hi},
          {"cells", cells},
          {"baseline", baseline},
          {"value", value},
          {"level", to_string(level)},
          {"judged", judged},
          {"degrade_limit", degrade_limit},
          {"quarantine_limit", quarantine_limit}};
}

nlohmann::json Judgement::to_json() const {
  nlohmann::json ms = nlohmann::json::array();
  for (const auto& m : metrics) ms.push_back(m.to_json());
  return {{"level", to_string(level)}, {"metrics", ms}, {"moved", moved}};
}

Judgement judge(const Samples& run, const Samples& baseline) {
  // Group the cells both runs have by (metric, subject).
  std::map<std::pair<std::string, std::string>,
           std::vector<std::pair<const std::vector<double>*, const std::vector<double>*>>>
      groups;
  for (const auto& [key, values] : run) {
    const auto b = baseline.find(key);
    if (b == baseline.end() || values.empty() || b->second.empty()) continue;
    groups[{std::get<0>(key), std::get<1>(key)}].push_back({&values, &b->second});
  }
  Judgement j;
  for (const auto& [ms, cells] : groups) {
    const auto rule = rules().find(ms.first);
    if (rule == rules().end()) continue;
    MetricJudgement m = judge_metric(ms.first, ms.second, rule->second, cells);
    if (m.judged && m.level != Level::kOk) {
      char line[160];
      std::snprintf(line, sizeof line, "%s %s x%.2f [%.2f, %.2f] (%s)", m.metric.c_str(), m.subject.c_str(), m.ratio,
                    m.lo, m.hi, to_string(m.level));
      j.moved.emplace_back(line);
      j.level = std::max(j.level, m.level);
    }
    j.metrics.push_back(std::move(m));
  }
  return j;
}

}  // namespace rig::health
