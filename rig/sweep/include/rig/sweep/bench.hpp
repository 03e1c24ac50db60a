#pragma once
// Bench configuration (fixtures/bench-*.json): where each device is and what the bench is. A
// simulated and a real bench differ only in this file. Loading validates every field; errors name
// the file and the field. Serial ports are given by path or by USB identity (resolved at connect
// time with libserialport); on the simulated bench an endpoint may be "sim:<key>", taken from
// rig-sim's READY line. Plain values; any thread.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocols/grbl.hpp"
#include "rig/core/scheduling.hpp"
#include "rig/transport/port_discovery.hpp"

namespace rig::sweep {

struct StandBench {
  transport::PortSpec port;
  unsigned baud = 115200;
  double x_min_mm = -800, x_max_mm = 0;  ///< soft limits rigd enforces (inside Grbl's own)
  bool has_z = false;
  double z_min_mm = -400, z_max_mm = 0;
  double z_mm_per_m = 1000;         ///< Z axis: machine mm per metre of height
  double height_at_z_min_m = 0.56;  ///< sensor height at z_min (with Z), or the fixed height
  double max_speed_mps = 1.5, accel_mps2 = 2.0;
  double rail_centre_mm = -400;             ///< machine X of the rail centre (world x = 0)
  std::string home = "home";                ///< home | unlock (stands without switches)
  protocols::grbl::Settings grbl_settings;  ///< what the controller's `$$` must show; empty: not checked
  bool write_settings = false;              ///< write them when they differ (else refuse to move)
};

struct KitBench {
  transport::PortSpec port;
  unsigned baud = 921600;
  double baseline_m = 0.038;
  std::string sensor_model = "ICU-10201";
  int sensor_a = 0, sensor_b = 1;
  double phase_sign = +1;
};

struct MocapBench {
  std::string address = "127.0.0.1:1510";  ///< Motive's command endpoint, or "sim:natnet"
  int32_t rigid_body_id = 1;
};

struct DroneBench {
  /// udp://host:port, radio://DEV/CHANNEL/RATE[/ADDRESS] (a Crazyradio), or "sim:crtp_udp"
  std::string link = "udp://127.0.0.1:19850";
  /// For radio://: empty for a real Crazyradio on USB; host:port or "sim:crazyradio" for the
  /// simulated dongle whose air is rig-sim's Crazyflie radio (the radio code path without hardware).
  std::string simulated_dongle;
  double max_thrust = 0.8;  ///< motor commands above this are refused
};

/// rigd's REST API. The token guards every route that moves hardware or changes data.
struct ApiBench {
  std::string listen = "127.0.0.1:8080";
  std::string token;       ///< inline (development benches); prefer token_file
  std::string token_file;  ///< relative to the bench file; its first line is the token
  bool protect_reads = false;
  bool protect_monitoring = false;  ///< /healthz and /metrics need the token (default: open to scrapers)
  std::string cors_origin;          ///< empty: no CORS
  /// PEM certificate (chain) and private key, relative to the bench file: rigd then serves
  /// HTTPS only (TLS 1.2+). Empty: plain HTTP (loopback, or behind a TLS-terminating proxy).
  std::string tls_cert, tls_key;
};

struct Bench {
  std::string id, description, origin;
  bool simulated = false;
  std::string sim_config;  ///< rig-sim config when simulated (the simulated operator's control socket comes from READY)
  std::string database = "batrig.sqlite";
  /// Elevated scheduling for rigd's I/O thread and a launched rig-sim ("fifo", "rr", "off",
  /// optionally ":PRIORITY"; rig/core/scheduling.hpp). rigd --sched overrides it.
  SchedRequest scheduling;
  StandBench stand;
  KitBench kit;
  MocapBench mocap;
  DroneBench drone;
  ApiBench api;
};

Bench bench_from_json(const nlohmann::json& j, const std::string& origin);
Bench load_bench(const std::string& path);

}  // namespace rig::sweep
