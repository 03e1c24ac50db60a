#pragma once
// Test helper: Red Swallow records straight from the IQ model for a given Motion, in the
// alternating A→B, B→A, A→B … schedule, plus the matching log header.
#include <vector>

#include "protocols/redswallow.hpp"
#include "sim/acoustics/iq_model.hpp"

namespace rig::test {

inline sim::AcousticParams quiet_params() {
  sim::AcousticParams p;
  p.thermal_noise_lsb = 0;
  return p;
}

inline std::vector<sim::SensorSpec> pair_sensors(double a = 0.038, double below = 0.0) {
  return {sim::SensorSpec{0, {-a / 2, 0, -below}}, sim::SensorSpec{1, {a / 2, 0, -below}}};
}

inline protocols::RsHeader header_for(const sim::IqModel& m, int samples, int odr) {
  protocols::RsHeader h;
  for (const auto& d : m.devices()) {
    protocols::RsSensorInfo s;
    s.id = d.spec.id;
    s.fop_hz = static_cast<uint32_t>(d.fop_hz + 0.5);
    s.nb_samples = samples;
    const double fs = d.fop_hz / odr;
    s.range_cm = protocols::rs_range_labels(samples * 343.0 / fs / 2.0 * 1000.0, samples, 0, 1);
    h.sensors.push_back(s);
  }
  return h;
}

/// n_records records starting at t0, one every `interval` seconds.
inline std::vector<protocols::RsRecord> synth_records(sim::IqModel& m, const sim::Motion& motion,
                                                      const sim::PulseConditions& cond, double t0, int n_records,
                                                      double interval = 4.886e-3, int odr = 2, int samples = 340) {
  std::vector<protocols::RsRecord> out;
  sim::SynthRecord rec;
  for (int s = 0; s < n_records; ++s) {
    const double t = t0 + s * interval;
    const int tx = s % 2, rx = 1 - tx;
    m.synthesize(motion, cond, tx, rx, t, odr, samples, rec);
    protocols::RsRecord r;
    r.time_s = t;
    r.tx_id = tx;
    r.rx_id = rx;
    r.iq = rec.iq;
    r.detected = rec.detected;
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace rig::test
