#include "rig/devices/ultrasonic_kit.hpp"

#include <chrono>

#include <cmath>
#include "rig/core/time.hpp"

namespace rig::devices {
namespace ek = protocols::evalkit;
using namespace std::chrono;

namespace {
constexpr double kCommandTimeoutS = 2.0;
double now_s() {
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}
}  // namespace

RedSwallowKit::RedSwallowKit(boost::asio::io_context& io, std::string path, unsigned baud)
    : io_(io), path_(std::move(path)), baud_(baud), link_(io), timeout_(io) {}

RedSwallowKit::~RedSwallowKit() {
  *alive_ = false;
  link_.close();
}

void RedSwallowKit::connect(Done done) {
  if (auto s = link_.open(path_, baud_); !s) {
    health_ = {HealthLevel::kFaulted, "evalkit: " + s.error().message};
    return done(s.error());
  }
  link_.start([this](std::string_view b) { on_data(b); },
              [this](const Error& e) {
                health_ = {HealthLevel::kFaulted, "evalkit: " + e.message};
                lifecycle_ = Lifecycle::kUnconfigured;
                fail_all(e);
              });
  request("!stop", [this, done = std::move(done)](Result<ek::Reply> r) {
    if (!r) return done(r.error());
    request("!hello", [this, done](Result<ek::Reply> h) {
      if (!h) return done(h.error());
      const auto* hello = std::get_if<ek::HelloReply>(&*h);
      if (!hello) return done(Error{Errc::kPermanent, "evalkit: unexpected reply to !hello"});
      hello_ = *hello;
      lifecycle_ = Lifecycle::kInactive;
      health_ = {};
      done(ok_status());
    });
  });
}

void RedSwallowKit::request(std::string line, std::function<void(Result<ek::Reply>)> done) {
  if (!link_.is_open()) return done(Error{Errc::kDisconnected, "evalkit: not connected"});
  queue_.push_back({std::move(line), std::move(done)});
  send_next();
}

void RedSwallowKit::send_next() {
  if (in_flight_ || queue_.empty()) return;
  in_flight_ = true;
  link_.write(queue_.front().line + "\n");
  timeout_.expires_after(rig::seconds(kCommandTimeoutS));
  timeout_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (ec || !*alive || !in_flight_) return;
    health_ = {HealthLevel::kDegraded, "evalkit: no reply to '" + queue_.front().line + "' within 2 s"};
    in_flight_ = false;
    auto p = std::move(queue_.front());
    queue_.pop_front();
    p.done(Error{Errc::kTimeout, health_.reason});
    send_next();
  });
}

void RedSwallowKit::on_data(std::string_view b) {
  decoder_.feed(b);
  while (auto it = decoder_.poll()) {
    if (auto* l = std::get_if<ek::KitStreamDecoder::Line>(&*it)) {
      on_text(l->text);
    } else if (auto* f = std::get_if<ek::KitStreamDecoder::Frame>(&*it)) {
      KitRecord k;
      k.record = ek::to_rs_record(f->record);
      k.first_sample = f->record.first;
      k.time_us = f->record.time_us;
      k.host_time_s = now_s();
      ++stats_.records;
      if (sink_) sink_(k);
    } else {
      ++stats_.bad_frames;
      last_bad_s_ = now_s();
    }
  }
}

void RedSwallowKit::on_text(const std::string& line) {
  if (line.rfind("#rig ", 0) == 0) {
    auto r = ek::parse_reply(line);
    if (r && std::holds_alternative<ek::DoneReply>(*r)) {
      if (on_done_) on_done_(std::get<ek::DoneReply>(*r).records);
      return;
    }
    if (!in_flight_ || queue_.empty()) return;  // a reply nobody waits for (e.g. after a timeout)
    timeout_.cancel();
    in_flight_ = false;
    auto p = std::move(queue_.front());
    queue_.pop_front();
    if (!r) {
      p.done(Error{Errc::kTransient, "evalkit: unparsable reply '" + line + "'"});
    } else if (auto* e = std::get_if<ek::ErrReply>(&*r)) {
      p.done(Error{Errc::kRejected,
                   "evalkit: '" + p.line + "': err " + std::to_string(static_cast<int>(e->code)) + " " + e->text});
    } else {
      p.done(*r);
    }
    send_next();
    return;
  }
  // Red Swallow header lines and chlog records (text mode).
  parser_.feed(line);
  parser_.feed("\n");
  while (auto e = parser_.poll()) {
    if (auto* rec = std::get_if<protocols::RsRecord>(&*e)) {
      KitRecord k;
      k.record = std::move(*rec);
      const auto* si = parser_.header().sensor(k.record.rx_id);
      k.first_sample = si ? si->first_skipped : 0;
      k.time_us = static_cast<uint64_t>(std::llround(k.record.time_s * 1e6));
      k.host_time_s = now_s();
      ++stats_.records;
      if (sink_) sink_(k);
    } else if (std::holds_alternative<protocols::RsError>(*e)) {
      ++stats_.bad_lines;
      last_bad_s_ = now_s();
    }
  }
}

void RedSwallowKit::configure(const KitSettings& s, Done done) {
  settings_ = s;
  ek::Configure c;
  c.odr_div = s.odr_div;
  c.samples = s.samples;
  c.first = s.first;
  c.count = s.count;
  ek::Sequence q{s.sequence};
  auto chain = std::make_shared<std::vector<std::string>>(std::vector<std::string>{
      ek::format_command(ek::Mode{s.binary}), ek::format_command(c), ek::format_command(q), "!timing"});
  auto step = std::make_shared<std::function<void(std::size_t)>>();
  *step = [this, chain, step, done = std::move(done)](std::size_t i) {
    if (i == chain->size()) return done(ok_status());
    request((*chain)[i], [this, i, step, done](Result<ek::Reply> r) {
      if (!r) return done(r.error());
      if (auto* t = std::get_if<ek::TimingReply>(&*r)) timing_ = *t;
      (*step)(i + 1);
    });
  };
  (*step)(0);
}

void RedSwallowKit::start(std::optional<uint32_t> count, std::optional<uint32_t> period_us, Sink sink, Done started) {
  sink_ = std::move(sink);
  request(ek::format_command(ek::Start{count, period_us}), [this, started = std::move(started)](Result<ek::Reply> r) {
    if (!r) return started(r.error());
    lifecycle_ = Lifecycle::kActive;
    started(ok_status());
  });
}

void RedSwallowKit::stop(Done done) {
  request("!stop", [this, done = std::move(done)](Result<ek::Reply> r) {
    lifecycle_ = Lifecycle::kInactive;
    done(r ? ok_status() : Status(r.error()));
  });
}

void RedSwallowKit::fail_all(const Error& e) {
  timeout_.cancel();
  in_flight_ = false;
  auto q = std::move(queue_);
  queue_.clear();
  for (auto& p : q) p.done(e);
}

void RedSwallowKit::close() {
  fail_all(Error{Errc::kCancelled, "evalkit: closed"});
  link_.close();
  lifecycle_ = Lifecycle::kUnconfigured;
}

Health RedSwallowKit::health() const {
  if (health_.level == HealthLevel::kOk && now_s() - last_bad_s_ < 5) {
    return {HealthLevel::kDegraded, "evalkit: corrupt records (bad CRC or garbled lines): " +
                                        std::to_string(stats_.bad_frames + stats_.bad_lines) + " so far"};
  }
  return health_;
}

}  // namespace rig::devices
