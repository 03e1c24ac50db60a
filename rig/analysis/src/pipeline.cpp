#include "rig/analysis/pipeline.hpp"

#include <cmath>
#include <istream>
#include <numbers>

namespace rig::analysis {

PipelineResult estimate_log(std::istream& in, const PipelineOptions& opt) {
  PipelineResult res;
  protocols::RedSwallowParser parser;
  std::optional<VelocityEstimator> est;
  std::vector<protocols::RsRecord> early;  // records before the header is complete (rare)
  std::string buf(1 << 16, '\0');
  bool eof = false;
  auto drain = [&] {
    while (auto ev = parser.poll()) {
      if (auto* r = std::get_if<protocols::RsRecord>(&*ev)) {
        if (parser.header().content != protocols::RsContent::kIq) {
          throw LogError(
              "the log holds amplitude data only (# Content: amp); velocity needs IQ "
              "(# Content: iq)");
        }
        if (!est) {
          est.emplace(opt.estimator, parser.header());
          if (opt.gyro_y) {
            const Series* g = opt.gyro_y;
            est->set_gyro([g](double t) { return g->at(t); });
          }
        }
        est->push(*r, res.estimates);
      } else if (auto* e = std::get_if<protocols::RsError>(&*ev)) {
        if (res.errors.size() < 50) res.errors.push_back(*e);
      }
    }
  };
  while (!eof) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    if (got == 0) break;
    parser.feed(std::string_view(buf.data(), got));
    drain();
    eof = !in;
  }
  parser.finish();
  drain();
  res.header = parser.header();
  res.parse = parser.stats();
  if (!est) {
    throw LogError(res.parse.records == 0 ? "no chlog records in the log (" + std::to_string(res.parse.lines) +
                                                " lines, " + std::to_string(res.parse.errors) + " malformed)"
                                          : "no usable records");
  }
  est->finish(res.estimates);
  res.stats = est->stats();
  if (res.stats.used == 0) {
    throw LogError("no records between sensors " + std::to_string(opt.estimator.sensor_a) + " and " +
                   std::to_string(opt.estimator.sensor_b) + " in the log");
  }
  res.sample_rate_hz = est->sample_rate_hz();
  res.speed_of_sound = est->speed_of_sound();
  res.carrier_hz = est->carrier_hz();
  FilterConfig fc = opt.filter;
  fc.dv_dphi =
      res.speed_of_sound * res.speed_of_sound / (4 * std::numbers::pi * opt.estimator.baseline_m * res.carrier_hz);
  apply_filter(res.estimates, fc, opt.acc_x);
  return res;
}

MethodScores score_methods(const std::vector<Estimate>& est, const Series& truth) {
  std::vector<Sample> paper, raw, filt;
  for (const auto& e : est) {
    if (e.reject == Reject::kCalibrating) continue;
    paper.push_back({e.t_s, e.v_paper, e.paper_accepted()});
    raw.push_back({e.t_s, e.v_raw, e.accepted()});
    filt.push_back({e.t_s, e.v, std::isfinite(e.v)});
  }
  return {score(paper, truth), score(raw, truth), score(filt, truth)};
}

}  // namespace rig::analysis
