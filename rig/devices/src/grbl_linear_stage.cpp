#include "rig/devices/grbl_linear_stage.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "rig/core/time.hpp"
#include "rig/transport/serial_stream.hpp"

namespace rig::devices {
namespace g = protocols::grbl;

namespace {
std::string num(double v) {
  return g::format_number(v, 3);
}
}  // namespace

GrblLinearStage::GrblLinearStage(boost::asio::io_context& io, GrblConfig cfg)
    : GrblLinearStage(io, std::move(cfg), std::make_unique<transport::SerialStream>(io, "stand")) {}

GrblLinearStage::GrblLinearStage(boost::asio::io_context& io, GrblConfig cfg,
                                 std::unique_ptr<transport::ByteStream> link)
    : io_(io),
      cfg_(std::move(cfg)),
      link_(std::move(link)),
      requests_(io, [this](const Requests::Request& r) { return timed_out(r); }),
      poll_timer_(io),
      sync_timer_(io),
      settle_timer_(io) {}

GrblLinearStage::~GrblLinearStage() {
  *alive_ = false;
  link_->close();
}

void GrblLinearStage::fault(std::string reason) {
  health_ = {HealthLevel::kFaulted, "stand: " + std::move(reason)};
  if (on_fault_) on_fault_(health_.reason);
}

void GrblLinearStage::connect(Done done) {
  synced_ = false;
  settings_fault_.clear();
  settling_ = false;
  settle_timer_.cancel();  // until Grbl's banner, the stream may start in the middle of a line
  if (auto s = link_->open(cfg_.path, cfg_.baud); !s) {
    fault(s.error().message);
    return done(s.error());
  }
  link_->start([this](std::string_view b) { on_data(b); },
               [this](const Error& e) {
                 fault(e.message);
                 lifecycle_ = Lifecycle::kUnconfigured;
                 sync_timer_.cancel();
                 if (on_banner_) banner_done(e);  // a connect or reset waiting for the banner
                 requests_.fail_all(e);
               });
  rx_.clear();
  // Synchronise on the banner that answers our own soft reset.
  soft_reset(
      [this, done = std::move(done)](Status s) {
        if (!s && (settings_fault_.empty() || !link_->is_open())) return done(s);
        lifecycle_ = Lifecycle::kInactive;  // connected; with wrong settings it refuses to move
        if (s) health_ = {};
        poll();
        done(std::move(s));
      },
      "no Grbl banner within 3 s of a soft reset on " + cfg_.path);
}

void GrblLinearStage::soft_reset(Done on_ready, std::string timeout_reason) {
  if (on_banner_) {  // a reset is already on its way: this one completes with it
    joined_.push_back(std::move(on_ready));
    return;
  }
  // After the banner, `$$` goes out first; `on_ready` (and any reset that joined) hears the
  // settings check's verdict.
  auto all = [this, on_ready = std::move(on_ready)](Status s) mutable {
    auto joined = std::exchange(joined_, {});
    on_ready(s);
    for (auto& j : joined) j(s);
  };
  on_banner_ = [this, all = std::move(all)](Status s) mutable {
    if (!s) return all(std::move(s));
    read_settings(std::move(all), cfg_.write_settings);
  };
  requests_.hold();  // nothing goes out until the banner
  if (!critical_) return send_reset(std::move(timeout_reason));
  // Grbl prints the message once it is in its critical loop, which clears any reset already
  // received (protocol.c): a reset sent earlier is lost. A controller that never prints it gets
  // the reset after kCriticalMessageWaitS anyway.
  deferred_reset_ = std::move(timeout_reason);
  sync_timer_.expires_after(rig::seconds(kCriticalMessageWaitS));
  sync_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (ec || !*alive || deferred_reset_.empty()) return;
    critical_ = false;
    send_reset(std::exchange(deferred_reset_, std::string()));
  });
}

void GrblLinearStage::send_reset(std::string timeout_reason) {
  link_->write(std::string(1, static_cast<char>(g::rt::kReset)));
  sync_timer_.expires_after(rig::seconds(3.0));
  sync_timer_.async_wait([this, alive = alive_, why = std::move(timeout_reason)](boost::system::error_code ec) {
    if (ec || !*alive || !on_banner_) return;
    fault(why);
    banner_done(Error{Errc::kTimeout, health_.reason});
  });
}

void GrblLinearStage::banner_done(Status s) {
  Done d = std::exchange(on_banner_, nullptr);
  auto alive = alive_;
  d(std::move(s));  // queues the settings check ahead of everything
  if (*alive) requests_.release();
}

void GrblLinearStage::on_data(std::string_view b) {
  rx_.append(b);
  std::size_t p;
  const auto alive = alive_;  // a completion run by on_line may destroy this driver
  while ((p = rx_.find('\n')) != std::string::npos) {
    std::string line = rx_.substr(0, p);
    rx_.erase(0, p + 1);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty()) on_line(line);
    if (!*alive) return;
  }
  if (rx_.size() > 4096) rx_.clear();  // garbage without line ends
}

void GrblLinearStage::on_line(std::string_view line) {
  const auto r = g::classify(line);
  if (std::holds_alternative<g::Ok>(r)) {
    requests_.complete(ok_status());  // no request in flight: the ok after a reset for a line we dropped
    return;
  }
  if (auto* e = std::get_if<g::Error>(&r)) {
    // At power-up (a reboot under us) or from a line that read the EEPROM: either way its data
    // was restored to the defaults, which the next settings check names.
    if (e->code == g::err::kEepromReadFail) eeprom_lost_ = true;
    if (const auto* head = requests_.in_flight()) {
      requests_.complete(Error{Errc::kRejected, "stand: '" + head->label + "': error:" + std::to_string(e->code) +
                                                    " (" + g::error_text(e->code) + ")"});
    }
    return;
  }
  if (auto* a = std::get_if<g::Alarm>(&r)) {
    critical_ = a->code == g::alarm::kHardLimit || a->code == g::alarm::kSoftLimit;
    fault("ALARM:" + std::to_string(a->code) + " (" + g::alarm_text(a->code) + ")");
    state_.state = "Alarm";
    lifecycle_ = Lifecycle::kInactive;
    return requests_.fail_all(Error{Errc::kRejected, health_.reason});
  }
  if (auto* s = std::get_if<g::Status>(&r)) {
    state_.state = s->state;
    state_.substate = s->substate;
    state_.x_mm = s->pos[0];
    state_.z_mm = s->pos[2];
    state_.feed_mm_min = s->feed;
    state_.pins = s->pins;
    state_.stamp_s = steady_now_s();
    ++reports_seen_;
    if (settling_) on_status_for_settle(*s);
    return;
  }
  if (auto* st = std::get_if<g::Setting>(&r); st && reading_settings_) {
    reading_[st->number] = std::strtod(st->value.c_str(), nullptr);
    return;
  }
  if (auto* m = std::get_if<g::Message>(&r); m && m->text == g::kResetToContinue) {
    critical_ = false;
    if (!deferred_reset_.empty()) send_reset(std::exchange(deferred_reset_, std::string()));
    return;
  }
  if (auto* f = std::get_if<g::Feedback>(&r)) {
    feedback_[f->kind] = f->text;
    return;
  }
  if (auto* b = std::get_if<g::Banner>(&r)) {
    banner_version_ = b->version;
    synced_ = true;
    critical_ = false;
    if (on_banner_) {
      // Grbl dropped whatever it had; a line still awaiting its reply never gets one. What was
      // asked for since waited (held) and goes out after the settings check.
      sync_timer_.cancel();
      if (requests_.in_flight()) requests_.complete(Error{Errc::kCancelled, "stand: soft reset"});
      return banner_done(ok_status());
    }
    // Nobody asked for a reset: the controller rebooted (power, USB re-enumeration, watchdog).
    // That also ends a settle: nothing of the held lines survived.
    lifecycle_ = Lifecycle::kInactive;
    settling_ = false;
    settle_timer_.cancel();
    fault("controller reset unexpectedly (banner received)");
    requests_.fail_all(Error{Errc::kDisconnected, health_.reason});
    return requests_.release();
  }
  if (auto* u = std::get_if<g::Unknown>(&r)) {
    if (!synced_) return;  // the tail of a line sent before we opened the port
    ++garbled_;
    last_garbled_s_ = steady_now_s();
    last_garbled_.clear();
    for (char ch : u->text.substr(0, 24)) last_garbled_ += std::isprint(static_cast<unsigned char>(ch)) ? ch : '?';
    return;
  }
  // [MSG:…], [GC:…], settings and the like: informational here.
}

Health GrblLinearStage::health() const {
  if (health_.level == HealthLevel::kOk && steady_now_s() - last_garbled_s_ < 5) {
    return {HealthLevel::kDegraded, "stand: garbled line from the controller: '" + last_garbled_ + "' (" +
                                        std::to_string(garbled_) + " so far)"};
  }
  return health_;
}

void GrblLinearStage::command(std::string line, Done done, double timeout_s) {
  if (!link_->is_open()) return done(Error{Errc::kDisconnected, "stand: not connected"});
  if (line.size() >= g::kLineBuffer)
    return done(Error{Errc::kInvalidArgument, "stand: line longer than 79 characters"});
  Requests::Request r;
  r.label = line;
  r.send = [this, l = std::move(line)] { link_->write(l + "\n"); };
  r.timeout_s = timeout_s > 0 ? timeout_s : cfg_.command_timeout_s;
  r.done = std::move(done);
  requests_.push(std::move(r));
}

Error GrblLinearStage::timed_out(const Requests::Request& r) {
  health_ = {HealthLevel::kDegraded, "stand: no reply to '" + r.label + "' within " + num(r.timeout_s) + " s"};
  return Error{Errc::kTimeout, health_.reason};
}

void GrblLinearStage::poll() {
  if (!link_->is_open()) return;
  link_->write("?");
  ++polls_sent_;
  poll_timer_.expires_after(rig::seconds(cfg_.poll_period_s));
  poll_timer_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (!ec && *alive) poll();
  });
}

void GrblLinearStage::home(Done done) {
  if (auto no = motion_refused(); !no) return done(no);
  command(
      "$H",
      [this, done = std::move(done)](Status s) {
        if (s) {
          lifecycle_ = Lifecycle::kActive;
          health_ = {};
        }
        done(std::move(s));
      },
      cfg_.homing_timeout_s);
}

void GrblLinearStage::unlock(Done done) {
  if (auto no = motion_refused(); !no) return done(no);
  command("$X", [this, done = std::move(done)](Status s) {
    if (s) {
      lifecycle_ = Lifecycle::kActive;
      health_ = {};
    }
    done(std::move(s));
  });
}

void GrblLinearStage::move_to(double x, std::optional<double> z, double feed, Done done) {
  const auto& L = cfg_.limits;
  if (auto no = motion_refused(); !no) return done(no);
  if (lifecycle_ != Lifecycle::kActive) {
    return done(Error{Errc::kInvalidArgument, health_.reason.empty() ? "stand: not active (home or unlock first)"
                                                                     : "stand: not active: " + health_.reason});
  }
  if (!(x >= L.x_min_mm && x <= L.x_max_mm)) {
    return done(Error{Errc::kInvalidArgument, "stand: X " + num(x) + " mm is outside the soft limits [" +
                                                  num(L.x_min_mm) + ", " + num(L.x_max_mm) + "]"});
  }
  if (z && (!cfg_.has_z || !(*z >= L.z_min_mm && *z <= L.z_max_mm))) {
    return done(Error{Errc::kInvalidArgument, cfg_.has_z ? "stand: Z " + num(*z) + " mm is outside the soft limits"
                                                         : "stand: this stand has no Z axis"});
  }
  if (!(feed > 0 && feed <= L.max_feed_mm_min)) {
    return done(Error{Errc::kInvalidArgument,
                      "stand: feed " + num(feed) + " mm/min is outside (0, " + num(L.max_feed_mm_min) + "]"});
  }
  const double motion_timeout = motion_timeout_s(x, z, feed);
  std::string line = "G90 G1 X" + num(x) + (z ? " Z" + num(*z) : "") + " F" + g::format_number(feed, 0);
  auto shared = std::make_shared<Done>(std::move(done));
  command(line, [this, shared, motion_timeout](Status s) {
    if (!s) return (*shared)(std::move(s));
    command(
        "G4 P0.01", [shared](Status b) { (*shared)(std::move(b)); }, motion_timeout);  // motion-done barrier
  });
}

void GrblLinearStage::reset(Done done) {
  if (!link_->is_open()) return done(Error{Errc::kDisconnected, "stand: not connected"});
  requests_.hold();  // before the failures: a caller that retries from its callback must wait
  requests_.fail_all(Error{Errc::kCancelled, "stand: soft reset"});
  settling_ = false;  // this reset settles it
  settle_timer_.cancel();
  soft_reset(
      [this, done = std::move(done)](Status s) {
        lifecycle_ = Lifecycle::kInactive;
        done(std::move(s));
      },
      "no banner within 3 s of a soft reset");
}

void GrblLinearStage::close() {
  poll_timer_.cancel();
  sync_timer_.cancel();
  settle_timer_.cancel();
  settling_ = false;
  if (on_banner_) banner_done(Error{Errc::kCancelled, "stand: closed"});
  requests_.fail_all(Error{Errc::kCancelled, "stand: closed"});
  link_->close();
  lifecycle_ = Lifecycle::kUnconfigured;
}

}  // namespace rig::devices
