#include "rig/daemon/device_set.hpp"

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>

#include "rig/core/await.hpp"
#include "rig/core/host_port.hpp"
#include "rig/core/time.hpp"
#include "rig/log/log.hpp"

namespace rig::daemon {
namespace asio = boost::asio;

namespace {

nlohmann::json device_json(Lifecycle l, const Health& h) {
  return {{"lifecycle", to_string(l)}, {"health", to_string(h.level)}, {"reason", h.reason}};
}

nlohmann::json link_json(const devices::LinkQuality& q) {
  return {{"uri", q.uri},           {"dongle", q.dongle},
          {"safelink", q.safelink}, {"transfers", q.transfers},
          {"acked", q.acked},       {"ack_rate", q.ack_rate()},
          {"retries", q.retries},   {"power_detected", q.power_detected},
          {"dropped", q.dropped},   {"lost_in_a_row", q.lost_in_a_row}};
}

Status named(const char* what, Status s) {
  if (s) return s;
  return Error{s.error().code, std::string(what) + ": " + s.error().message};
}

// The Crazyflie's log block for a point: flow, ToF height, gyro, the onboard estimate,
// accelerometer and flow quality, at 100 Hz (period 10 ms).
const std::vector<std::string> kTelemetry = {"motion.deltaX",    "range.zrange", "gyro.y",
                                             "stateEstimate.vx", "acc.x",        "motion.squal"};

}  // namespace

DeviceSet::DeviceSet(asio::io_context& io, const sweep::Bench& bench, const Endpoints& ep, storage::RunWriter& store,
                     EventBus& bus, DaemonCounters& counters)
    : io_(io), bench_(bench), store_(store), bus_(bus), counters_(counters) {
  devices::GrblConfig gc;
  gc.path = ep.stand;
  gc.baud = bench_.stand.baud;
  gc.has_z = bench_.stand.has_z;
  gc.limits = {bench_.stand.x_min_mm, bench_.stand.x_max_mm, bench_.stand.z_min_mm, bench_.stand.z_max_mm,
               bench_.stand.max_speed_mps * 60000};
  gc.expected = bench_.stand.grbl_settings;
  gc.write_settings = bench_.stand.write_settings;
  stand_ = std::make_unique<devices::GrblLinearStage>(io, gc);
  kit_ = std::make_unique<devices::RedSwallowKit>(io, ep.kit, bench_.kit.baud);
  const auto mocap = parse_host_port(ep.mocap);
  if (!mocap) throw std::invalid_argument("mocap address '" + ep.mocap + "': must be host:port");
  mocap_ = std::make_unique<devices::NatNetMocapSource>(io, mocap->first, mocap->second, bench_.mocap.rigid_body_id);
  auto link = devices::make_crtp_link(io, ep.drone, ep.dongle);
  if (!link) throw std::invalid_argument(link.error().message);  // the bench check refuses these first
  drone_ = std::make_unique<devices::CrtpDrone>(io, std::move(link.value()));
  up_timer_ = std::make_unique<asio::steady_timer>(io);
  // A stand fault stops spinning motors at once, whatever the sweep is doing: between moves (the
  // settle and the static lead) no stand request is in flight to fail, and the aimed soak measured
  // 1.42 s before the next move found the alarm.
  stand_->on_fault([this](const std::string& why) {
    if (!drone_->motors_on()) return;
    log::get("rigd")->warn("{}: motors stopped", why);
    drone_->stop_motors();
  });
  mocap_->set_sink([this](const devices::MocapSample& m) {
    mocap_clock_.add(m.t_exposure_s, m.host_time_s);  // all frames, between points too
    if (!recording_) return;
    recording_->mocap.push_back(m);
    ++counters_.mocap_samples;
    store_.mocap(m);
  });
}

DeviceSet::~DeviceSet() = default;

void DeviceSet::bring_up() {
  if (bringing_up_ || up_) return;
  bringing_up_ = true;
  asio::co_spawn(
      io_,
      [this]() -> asio::awaitable<void> {
        const Status s = co_await bring_up_devices();
        bringing_up_ = false;
        up_timer_->cancel();
        bus_.emit("state", {{"event", s ? "devices_up" : "devices_failed"}, {"error", bring_up_error_}}, "rigd", false);
      },
      asio::detached);
}

asio::awaitable<Status> DeviceSet::ensure_up() {
  while (bringing_up_) {  // the start-up bring-up is still going: wait for it, don't race it
    up_timer_->expires_at(asio::steady_timer::time_point::max());
    boost::system::error_code ec;
    co_await up_timer_->async_wait(asio::redirect_error(asio::use_awaitable, ec));
  }
  if (up_) co_return ok_status();
  co_return co_await bring_up_devices();
}

asio::awaitable<Status> DeviceSet::home_stand() {
  co_return co_await await_status([&](auto d) { bench_.stand.home == "home" ? stand_->home(d) : stand_->unlock(d); });
}

asio::awaitable<Status> DeviceSet::bring_up_devices() {
  const Status s = co_await connect_all();
  up_ = s.ok();  // the one place the outcome is recorded (start-up and a sweep's own bring-up)
  bring_up_error_ = s ? "" : s.error().what();
  co_return s;
}

asio::awaitable<Status> DeviceSet::connect_all() {
  if (stand_->lifecycle() != Lifecycle::kActive) {
    if (stand_->lifecycle() == Lifecycle::kUnconfigured) {
      if (auto s = co_await await_status([&](auto d) { stand_->connect(d); }); !s) co_return named("stand", s);
    }
    if (auto s = co_await home_stand(); !s) co_return named("stand homing", s);
  }
  if (kit_->lifecycle() == Lifecycle::kUnconfigured) {
    if (auto s = co_await await_status([&](auto d) { kit_->connect(d); }); !s) co_return named("evalkit", s);
  }
  if (kit_clock_.buckets() == 0) {
    // Named, not temporaries in the co_await: GCC 12 destroys those twice.
    std::function<asio::awaitable<Status>()> rest = [this] { return connect_mocap_and_drone(); };
    auto warmed = kit_warm_up(std::move(rest));
    co_return co_await std::move(warmed);
  }
  co_return co_await connect_mocap_and_drone();
}

// The kit streams (its default window) while `meanwhile` connects the rest, for at least
// kKitWarmUpS: its records only seed the clock tracker.
asio::awaitable<Status> DeviceSet::kit_warm_up(std::function<asio::awaitable<Status>()> meanwhile) {
  const double t0 = steady_now_s();
  devices::KitSettings small;  // a short readout: the link stays far from full
  small.count = 32;
  Status kit = co_await await_status([&](auto d) { kit_->configure(small, d); });
  if (kit) kit = co_await await_status([&](auto d) { start_kit(d); });
  const Status rest = co_await meanwhile();
  if (kit) {
    if (const double left = kKitWarmUpS - (steady_now_s() - t0); rest && left > 0) co_await sleep_for(left);
    kit = co_await await_status([&](auto d) { kit_->stop(d); });
  }
  if (!rest) co_return rest;
  co_return kit ? kit : named("evalkit warm-up", kit);
}

asio::awaitable<Status> DeviceSet::connect_mocap_and_drone() {
  if (mocap_->lifecycle() == Lifecycle::kUnconfigured) {
    if (auto s = co_await await_status([&](auto d) { mocap_->connect(d); }); !s) co_return named("mocap", s);
  }
  if (drone_->lifecycle() == Lifecycle::kUnconfigured) {
    if (auto s = co_await await_status([&](auto d) { drone_->connect(d); }); !s) co_return named("crazyflie", s);
    if (const auto q = drone_->link_quality()) {
      log::get("rigd")->info("crazyflie: {} through {}, safelink {}", q->uri, q->dongle, q->safelink ? "on" : "off");
    }
    if (auto s = co_await drone_telemetry(); !s) co_return named("crazyflie telemetry", s);
  }
  co_return ok_status();
}

asio::awaitable<Status> DeviceSet::drone_telemetry() {
  co_return co_await await_status([&](auto d) {
    drone_->start_log(
        1, kTelemetry, 10,
        [this](const devices::TelemetrySample& s) {
          drone_clock_.add(s.t_drone_s, s.host_time_s);
          if (!recording_) return;
          recording_->telemetry.push_back(s);
          ++counters_.telemetry_samples;
          store_.telemetry(s);
        },
        d);
  });
}

asio::awaitable<Status> DeviceSet::retry(std::string device, std::function<void(std::function<void(Status)>)> connect,
                                         std::function<bool()> cancelled) {
  double waited = 0;
  for (double step = 0.25;; step = std::min(2.0, step * 2)) {
    const Status k = co_await await_status(connect);
    if (k || cancelled() || waited >= kReconnectWindowS) co_return k;
    if (waited == 0)
      bus_.emit("fault", {{"device", device}, {"error", k.error().what()}, {"retrying_s", kReconnectWindowS}}, "rigd",
                false);
    co_await sleep_for(step);
    waited += step;
  }
}

// A stand that timed out may have lost replies, and a critical alarm (hard or soft limit)
// ignores everything until a soft reset: resynchronise with a reset (connect resets too), then
// home or unlock as the bench says.
asio::awaitable<Status> DeviceSet::recover_stand(std::function<bool()> cancelled) {
  Status k = ok_status();
  if (stand_->lifecycle() == Lifecycle::kUnconfigured)
    k = co_await retry(
        "stand", [&](auto d) { stand_->connect(d); }, cancelled);
  else
    k = co_await await_status([&](auto d) { stand_->reset(d); });
  if (k) k = co_await home_stand();
  co_return k;
}

asio::awaitable<void> DeviceSet::recover(std::size_t position, std::function<bool()> cancelled) {
  auto report = [&](const char* device, const Status& k) {
    bus_.emit("fault", {{"device", device}, {"recover", k ? "ok" : k.error().what()}, {"point", position}});
  };
  // A kit that failed (dropped, stalled) starts over: connect stops any stream it may still be
  // sending and says hello again.
  if (kit_->lifecycle() != Lifecycle::kUnconfigured && kit_->needs_resync()) kit_->close();
  if (kit_->lifecycle() == Lifecycle::kUnconfigured)
    report("evalkit", co_await retry(
                          "evalkit", [&](auto d) { kit_->connect(d); }, cancelled));
  if (stand_->lifecycle() != Lifecycle::kActive || stand_->needs_resync())
    report("stand", co_await recover_stand(cancelled));
  if (mocap_->lifecycle() == Lifecycle::kUnconfigured)
    report("mocap", co_await retry(
                        "mocap", [&](auto d) { mocap_->connect(d); }, cancelled));
  if (drone_->lifecycle() != Lifecycle::kUnconfigured && drone_->health().level == HealthLevel::kFaulted) {
    // The link was lost: the firmware drops log blocks after 1 s of silence, so start over.
    bus_.emit("fault", {{"device", "crazyflie"}, {"error", drone_->health().reason}, {"point", position}});
    drone_->close();
  }
  if (drone_->lifecycle() == Lifecycle::kUnconfigured) {
    Status k = co_await retry(
        "crazyflie", [&](auto d) { drone_->connect(d); }, cancelled);
    if (k) k = co_await drone_telemetry();  // connect() + the telemetry block, as at bring-up
    report("crazyflie", k);
  }
}

void DeviceSet::record_into(analysis::PointRecording* rec) {
  recording_ = rec;
  seq_ = 0;
}

analysis::PointRecording DeviceSet::new_recording() const {
  analysis::PointRecording rec;
  rec.header = kit_->header();
  rec.header.sensors.clear();
  for (const auto& [id, f] : kit_->identity().sensors) {
    protocols::RsSensorInfo si;
    si.id = id;
    si.fop_hz = f;
    rec.header.sensors.push_back(si);  // the readout window is filled in per point
  }
  return rec;
}

void DeviceSet::on_kit_record(const devices::KitRecord& k) {
  // The kit stamps the trigger; the record can only leave once it is complete (the minimum gap:
  // window + kit overhead) and is whole at the host once its last byte is through the link; both
  // change with the window from point to point. Align that instant so only transport delay remains.
  kit_clock_.add(static_cast<double>(k.time_us) * 1e-6 + kit_record_latency_s(), k.host_time_s);
  if (!recording_) return;  // the warm-up: the tracker only
  recording_->pulses.push_back(k);
  ++counters_.pulses;
  store_.pulse(seq_++, k);
}

double DeviceSet::kit_record_latency_s() const {
  const auto& t = kit_->timing();
  const double on_link = t.link_bytes_per_s ? static_cast<double>(t.record_bytes) / t.link_bytes_per_s : 0.0;
  return t.min_gap_us * 1e-6 + on_link;
}

void DeviceSet::start_kit(std::function<void(Status)> done) {
  const std::optional<uint32_t> none;
  kit_->start(
      none, none, [this](const devices::KitRecord& k) { on_kit_record(k); }, std::move(done));
}

void DeviceSet::fit_clocks(analysis::PointRecording& rec) const {
  rec.kit_clock = kit_clock_.fit();
  rec.mocap_clock = mocap_clock_.fit();
  rec.drone_clock = drone_clock_.fit();
}

void DeviceSet::stop_motion() {
  stand_->feed_hold();
  drone_->stop_motors();
}

void DeviceSet::close_all() {
  drone_->close();
  mocap_->close();
  kit_->close();
  stand_->close();
}

nlohmann::json DeviceSet::status() const {
  nlohmann::json d = {{"stand", device_json(stand_->lifecycle(), stand_->health())},
                      {"evalkit", device_json(kit_->lifecycle(), kit_->health())},
                      {"mocap", device_json(mocap_->lifecycle(), mocap_->health())},
                      {"crazyflie", device_json(drone_->lifecycle(), drone_->health())}};
  if (const auto q = drone_->link_quality()) d["crazyflie"]["link"] = link_json(*q);
  d["stand"]["x_mm"] = stand_->state().x_mm;
  d["stand"]["state"] = stand_->state().state;
  return d;
}

}  // namespace rig::daemon
