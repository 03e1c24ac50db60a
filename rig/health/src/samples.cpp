// The figures of a stored run's graded points that health compares, one value per point.
#include <cmath>

#include "rig/health/judge.hpp"
#include "rig/storage/statement.hpp"

namespace rig::health {
namespace {

using storage::Statement;

// Cells by surface and height (mm, so 0.40 and 0.4000001 are one cell).
constexpr const char* kCell = "json_extract(p.params_json, '$.surface'), json_extract(p.params_json, '$.height_m')";

void add(Samples& s, const char* metric, const std::string& subject, Statement& q, int surface_col, double v) {
  if (!std::isfinite(v)) return;
  const std::string surface = q.is_null(surface_col) ? "?" : q.text(surface_col);
  const int mm = static_cast<int>(std::lround(q.num(surface_col + 1) * 1000));
  s[{metric, subject, surface, mm}].push_back(v);
}

}  // namespace

Samples collect_samples(storage::Db& db, int64_t run) {
  Samples s;
  Statement m(db, std::string("SELECT m.method, m.mse, m.bias, m.std, m.n, m.rejected, ") + kCell +
                      " FROM metrics m JOIN points p ON p.id = m.point_id WHERE p.run_id = ? AND p.status = 'done'");
  m.bind(1, run);
  while (m.step()) {
    const std::string method = m.text(0);
    add(s, "mse", method, m, 6, m.num(1));
    add(s, "abs_bias", method, m, 6, std::abs(m.num(2)));
    add(s, "std", method, m, 6, m.num(3));
    const double n = m.num(4), rejected = m.num(5);
    if (n + rejected > 0) add(s, "rejection_rate", method, m, 6, rejected / (n + rejected));
  }
  Statement a(db, std::string("SELECT a.device, a.residual_rms_s, ") + kCell +
                      " FROM alignment a JOIN points p ON p.id = a.point_id WHERE p.run_id = ? AND p.status = 'done'");
  a.bind(1, run);
  while (a.step()) add(s, "residual_rms_s", a.text(0), a, 2, a.num(1));
  // Pairs formed per second of the point's estimates, and the flow sensor's mean surface quality.
  Statement e(db, std::string("SELECT COUNT(*), MAX(e.t) - MIN(e.t), ") + kCell +
                      " FROM estimates e JOIN points p ON p.id = e.point_id WHERE p.run_id = ? AND p.status = 'done' "
                      "GROUP BY p.id");
  e.bind(1, run);
  while (e.step())
    if (e.num(1) > 0) add(s, "pair_rate", "kit", e, 2, e.num(0) / e.num(1));
  Statement f(db, std::string("SELECT AVG(t.value), ") + kCell +
                      " FROM telemetry t JOIN points p ON p.id = t.point_id WHERE p.run_id = ? AND p.status = 'done' "
                      "AND t.name = 'motion.squal' GROUP BY p.id");
  f.bind(1, run);
  while (f.step()) add(s, "squal", "flow", f, 1, f.num(0));
  return s;
}

}  // namespace rig::health
