#include "rig/devices/redswallow_kit.hpp"

#include <cmath>
#include <cstdio>

#include "rig/core/await.hpp"
#include "rig/core/time.hpp"
#include "rig/transport/serial_stream.hpp"

namespace rig::devices {
namespace ek = protocols::evalkit;
using boost::asio::awaitable;

RedSwallowKit::RedSwallowKit(boost::asio::io_context& io, std::string path, unsigned baud)
    : RedSwallowKit(io, std::make_unique<transport::SerialStream>(io, "kit"), std::move(path), baud) {}

RedSwallowKit::RedSwallowKit(boost::asio::io_context& io, std::unique_ptr<transport::ByteStream> link, std::string path,
                             unsigned baud, double command_timeout_s)
    : io_(io),
      path_(std::move(path)),
      baud_(baud),
      link_(std::move(link)),
      command_timeout_s_(command_timeout_s),
      requests_(io, [this](const Requests::Request& r) { return timed_out(r); }) {}

RedSwallowKit::~RedSwallowKit() {
  *alive_ = false;
  link_->close();
}

void RedSwallowKit::connect(Done done) {
  if (auto s = link_->open(path_, baud_); !s) {
    health_ = {HealthLevel::kFaulted, "evalkit: " + s.error().message};
    return done(s.error());
  }
  link_->start([this](std::string_view b) { on_data(b); },
               [this](const Error& e) {
                 health_ = {HealthLevel::kFaulted, "evalkit: " + e.message};
                 lifecycle_ = Lifecycle::kUnconfigured;
                 requests_.fail_all(e);
               });
  run_sequence(io_, connect_sequence(alive_), std::move(done), "evalkit: connect");
}

// Each step returns at the first error without touching the driver: close() and destruction
// fail every pending request, so a dead driver is never dereferenced.
awaitable<Status> RedSwallowKit::connect_sequence(std::shared_ptr<bool> alive) {
  if (!*alive) co_return Error{Errc::kCancelled, "evalkit: closed"};
  // Named, not temporaries: GCC 12 destroys temporaries in a co_await expression twice.
  const std::string stop = "!stop", hello_line = "!hello";
  if (const auto stopped = co_await ask(stop); !stopped) co_return stopped.error();  // a stream left running
  const auto h = co_await ask(hello_line);
  if (!h) co_return h.error();
  const auto* hello = std::get_if<ek::HelloReply>(&*h);
  if (!hello) co_return Error{Errc::kPermanent, "evalkit: unexpected reply to !hello"};
  hello_ = *hello;
  lifecycle_ = Lifecycle::kInactive;
  health_ = {};
  co_return ok_status();
}

awaitable<Result<ek::Reply>> RedSwallowKit::ask(const std::string& line) {
  return await_result<ek::Reply>([this, line](Requests::Done done) { request(line, std::move(done)); });
}

void RedSwallowKit::request(std::string line, std::function<void(Result<ek::Reply>)> done) {
  if (!link_->is_open()) return done(Error{Errc::kDisconnected, "evalkit: not connected"});
  Requests::Request r;
  r.label = line;
  r.send = [this, l = std::move(line)] { link_->write(l + "\n"); };
  r.timeout_s = command_timeout_s_;
  r.done = std::move(done);
  requests_.push(std::move(r));
}

Error RedSwallowKit::timed_out(const Requests::Request& r) {
  char within[32];
  std::snprintf(within, sizeof within, "%g", r.timeout_s);
  health_ = {HealthLevel::kDegraded, "evalkit: no reply to '" + r.label + "' within " + within + " s"};
  return Error{Errc::kTimeout, health_.reason};
}

void RedSwallowKit::on_data(std::string_view b) {
  decoder_.feed(b);
  const auto alive = alive_;  // a completion or the sink may destroy this driver
  while (auto it = decoder_.poll()) {
    if (auto* l = std::get_if<ek::KitStreamDecoder::Line>(&*it)) {
      on_text(l->text);
    } else if (auto* f = std::get_if<ek::KitStreamDecoder::Frame>(&*it)) {
      KitRecord k;
      k.record = ek::to_rs_record(f->record);
      k.first_sample = f->record.first;
      k.time_us = f->record.time_us;
      k.host_time_s = steady_now_s();
      ++stats_.records;
      if (sink_) sink_(k);
    } else {
      ++stats_.bad_frames;
      last_bad_s_ = steady_now_s();
    }
    if (!*alive) return;
  }
}

void RedSwallowKit::on_text(const std::string& line) {
  if (line.rfind("#rig ", 0) == 0) {
    auto r = ek::parse_reply(line);
    if (r && std::holds_alternative<ek::DoneReply>(*r)) {
      if (on_done_) on_done_(std::get<ek::DoneReply>(*r).records);
      return;
    }
    const auto* head = requests_.in_flight();
    if (!head) return;  // a reply nobody waits for (e.g. after a timeout)
    if (!r) {
      requests_.complete(Error{Errc::kTransient, "evalkit: unparsable reply '" + line + "'"});
    } else if (auto* e = std::get_if<ek::ErrReply>(&*r)) {
      requests_.complete(Error{Errc::kRejected, "evalkit: '" + head->label + "': err " +
                                                    std::to_string(static_cast<int>(e->code)) + " " + e->text});
    } else {
      requests_.complete(std::move(*r));
    }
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
      k.host_time_s = steady_now_s();
      ++stats_.records;
      if (sink_) sink_(k);
    } else if (std::holds_alternative<protocols::RsError>(*e)) {
      ++stats_.bad_lines;
      last_bad_s_ = steady_now_s();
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
  std::vector<std::string> lines{ek::format_command(ek::Mode{s.binary}), ek::format_command(c), ek::format_command(q),
                                 "!timing"};
  run_sequence(io_, configure_sequence(alive_, std::move(lines)), std::move(done), "evalkit: configure");
}

awaitable<Status> RedSwallowKit::configure_sequence(std::shared_ptr<bool> alive, std::vector<std::string> lines) {
  if (!*alive) co_return Error{Errc::kCancelled, "evalkit: closed"};
  for (const auto& line : lines) {
    const auto r = co_await ask(line);
    if (!r) co_return r.error();
    if (const auto* t = std::get_if<ek::TimingReply>(&*r)) timing_ = *t;
  }
  co_return ok_status();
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
    if (link_->is_open()) lifecycle_ = Lifecycle::kInactive;  // a lost port stays Unconfigured
    done(r ? ok_status() : Status(r.error()));
  });
}

void RedSwallowKit::close() {
  requests_.fail_all(Error{Errc::kCancelled, "evalkit: closed"});
  link_->close();
  lifecycle_ = Lifecycle::kUnconfigured;
}

Health RedSwallowKit::health() const {
  if (health_.level == HealthLevel::kOk && steady_now_s() - last_bad_s_ < 5) {
    return {HealthLevel::kDegraded, "evalkit: corrupt records (bad CRC or garbled lines): " +
                                        std::to_string(stats_.bad_frames + stats_.bad_lines) + " so far"};
  }
  return health_;
}

}  // namespace rig::devices
