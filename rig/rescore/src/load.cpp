// A point's recording rebuilt from its rows: what analysis::analyse was given after the point.
#include <cstring>
#include <stdexcept>

#include "rig/analysis/recording_context.hpp"
#include "rig/rescore/rescore.hpp"
#include "rig/storage/statement.hpp"

namespace rig::rescore {
namespace {

using storage::Statement;

void load_pulses(storage::Db& db, int64_t pid, analysis::PointRecording& rec) {
  Statement q(db,
              "SELECT tx, rx, kit_time_us, host_time, first_sample, iq FROM pulses WHERE point_id = ? ORDER BY seq");
  q.bind(1, pid);
  while (q.step()) {
    devices::KitRecord k;
    k.record.tx_id = static_cast<int>(q.integer(0));
    k.record.rx_id = static_cast<int>(q.integer(1));
    k.time_us = static_cast<uint64_t>(q.integer(2));
    k.host_time_s = q.num(3);
    k.first_sample = static_cast<int>(q.integer(4));
    const std::string iq = q.blob(5);
    k.record.iq.resize(iq.size() / sizeof(protocols::IqSample));
    std::memcpy(k.record.iq.data(), iq.data(), k.record.iq.size() * sizeof(protocols::IqSample));
    rec.pulses.push_back(std::move(k));
  }
}

void load_mocap(storage::Db& db, int64_t pid, analysis::PointRecording& rec) {
  Statement q(db, "SELECT t, host_time, x, y, z, tracked, latency_s FROM mocap WHERE point_id = ? ORDER BY rowid");
  q.bind(1, pid);
  while (q.step()) {
    devices::MocapSample m;
    m.t_exposure_s = q.num(0);
    m.host_time_s = q.num(1);
    m.pos = {q.num(2), q.num(3), q.num(4)};
    m.tracked = q.integer(5) != 0;
    m.latency_s = q.num(6);
    rec.mocap.push_back(m);
  }
}

// A sample's values were written as consecutive rows with the same drone and host times: rows
// in insertion order regroup into the samples that arrived.
void load_telemetry(storage::Db& db, int64_t pid, analysis::PointRecording& rec) {
  Statement q(db, "SELECT t, host_time, name, value FROM telemetry WHERE point_id = ? ORDER BY rowid");
  q.bind(1, pid);
  while (q.step()) {
    const double t = q.num(0), host = q.num(1);
    if (rec.telemetry.empty() || rec.telemetry.back().t_drone_s != t || rec.telemetry.back().host_time_s != host) {
      devices::TelemetrySample s;
      s.t_drone_s = t;
      s.host_time_s = host;
      rec.telemetry.push_back(std::move(s));
    }
    rec.telemetry.back().values.emplace_back(q.text(2), q.num(3));
  }
}

// HostTiming as stored (HostTiming::to_json): only what the analysis reads back is restored.
analysis::HostTiming host_timing(const nlohmann::json& j) {
  analysis::HostTiming h;
  if (!j.is_object()) return h;
  h.io_stall_max_s = j.value("io_stall_max_ms", 0.0) / 1e3;
  h.kit_arrival_gap_s = j.value("kit_arrival_gap_ms", 0.0) / 1e3;
  h.telemetry_arrival_gap_s = j.value("telemetry_arrival_gap_ms", 0.0) / 1e3;
  h.sim_status_unknown = j.value("sim_status", "") == "unknown";
  if (j.contains("sim_lag")) {
    h.sim_behind = j.value("sim_behind", uint64_t{0});
    h.sim_lag = j["sim_lag"];
    h.sim_behind_limit_ms = j.value("sim_behind_limit_ms", 0.0);
  }
  return h;
}

}  // namespace

sweep::KitBench load_recording(storage::Db& db, int64_t pid, analysis::PointRecording& rec) {
  Statement q(db, "SELECT recording_json, host_timing_json FROM points WHERE id = ?");
  q.bind(1, pid);
  if (!q.step()) throw std::out_of_range("no point " + std::to_string(pid));
  if (q.is_null(0)) throw std::invalid_argument("its recording context was not stored (recorded before schema 6)");
  nlohmann::json ctx;
  try {
    ctx = nlohmann::json::parse(q.text(0));
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("recording context is not JSON: ") + e.what());
  }
  const sweep::KitBench kit = analysis::recording_from_context(ctx, rec);
  if (!q.is_null(1)) rec.host = host_timing(nlohmann::json::parse(q.text(1), nullptr, false));
  load_pulses(db, pid, rec);
  load_mocap(db, pid, rec);
  load_telemetry(db, pid, rec);
  return kit;
}

}  // namespace rig::rescore
