#include "rig/devices/crazyradio_link.hpp"

#include <algorithm>

#include "rig/log/log.hpp"

namespace rig::devices {
namespace cr = protocols::crazyradio;

CrazyradioLink::CrazyradioLink(boost::asio::io_context& io, cr::Uri uri, std::unique_ptr<RadioDongle> dongle)
    : io_(io), uri_(std::move(uri)), dongle_(std::move(dongle)), backoff_(io), trace_(log::get("crazyflie")) {
  quality_.uri = uri_.to_string();
}

CrazyradioLink::~CrazyradioLink() {
  *alive_ = false;
  close();
}

Status CrazyradioLink::open(OnPacket on_packet, OnProblem on_problem) {
  auto info = dongle_->open();
  if (!info) return Error{info.error().code, quality_.uri + ": " + info.error().message};
  quality_ = LinkQuality{};
  outcome_next_ = recent_acked_ = 0;
  quality_.uri = uri_.to_string();
  quality_.dongle = info->description;
  if (info->bcd_device < cr::kMinFirmwareBcd)
    log::get("rigd")->warn("{}: Crazyradio firmware older than 0.4; update it", quality_.uri);
  on_packet_ = std::move(on_packet);
  on_problem_ = std::move(on_problem);
  open_ = true;
  phase_ = Phase::kConfiguring;
  safelink_tries_ = empty_in_a_row_ = 0;
  configure(0);
  return ok_status();
}

void CrazyradioLink::configure(std::size_t step) {
  const auto seq = cr::configure(uri_, kArc);
  if (step == seq.size()) {
    phase_ = Phase::kSafelink;
    return pump();
  }
  dongle_->control(seq[step], [this, alive = alive_, step](Status st) {
    if (!*alive || !open_) return;
    if (st) return configure(step + 1);
    problem(Error{st.error().code, "configuring the Crazyradio: " + st.error().message});
    if (st.error().code == Errc::kDisconnected) return close();
    backoff_.expires_after(std::chrono::seconds(1));  // a refused request: try the sequence again
    backoff_.async_wait([this, alive](boost::system::error_code ec) {
      if (!ec && *alive && open_) configure(0);
    });
  });
}

void CrazyradioLink::send(const protocols::crtp::Packet& p) {
  if (!open_) return;
  if (queue_.size() >= kQueueLimit) {
    // Drop the oldest waiting packet; the front may be in flight and is resent as it was.
    queue_.erase(queue_.begin() + (busy_ ? 1 : 0));
    ++quality_.dropped;
  }
  queue_.push_back(p.bytes());
  if (waiting_) {
    waiting_ = false;
    backoff_.cancel();
  }
  pump();
}

void CrazyradioLink::pump() {
  if (!open_ || busy_ || waiting_) return;
  if (phase_ == Phase::kSafelink) return transfer(cr::link::safelink_enable(), false);
  if (phase_ != Phase::kRunning) return;
  if (!queue_.empty()) return transfer(queue_.front(), true);
  if (empty_in_a_row_ >= kEmptyBeforeBackoff) return wait_then_pump();
  transfer(std::string(1, static_cast<char>(cr::link::kPollPacket)), false);
}

void CrazyradioLink::wait_then_pump() {
  waiting_ = true;
  backoff_.expires_after(
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(kBackoffS)));
  backoff_.async_wait([this, alive = alive_](boost::system::error_code ec) {
    if (ec || !*alive || !waiting_) return;
    waiting_ = false;
    if (!open_ || busy_) return;
    // After a back-off the next transfer goes out whatever the counters say.
    if (phase_ == Phase::kRunning && queue_.empty())
      return transfer(std::string(1, static_cast<char>(cr::link::kPollPacket)), false);
    pump();
  });
}

void CrazyradioLink::transfer(std::string packet, bool from_queue) {
  busy_ = true;
  ++quality_.transfers;
  if (phase_ == Phase::kRunning && quality_.safelink) packet = safelink_.stamp(std::move(packet));
  log::trace_bytes(*trace_, "tx", packet);
  dongle_->transfer(std::move(packet), [this, alive = alive_, from_queue](Result<std::string> in) {
    if (!*alive) return;
    busy_ = false;
    if (open_) on_in(std::move(in), from_queue);
  });
}

void CrazyradioLink::on_in(Result<std::string> in, bool from_queue) {
  if (!in) {
    problem(Error{in.error().code, "Crazyradio: " + in.error().message});
    if (in.error().code == Errc::kDisconnected) return close();
    return wait_then_pump();
  }
  const auto a = cr::Ack::parse(*in);
  if (!a) {
    problem(Error{Errc::kTransient, "Crazyradio: an empty IN transfer"});
    return wait_then_pump();
  }
  log::trace_bytes(*trace_, "rx", *in);
  count_outcome(a->ack);
  if (a->ack) return on_ack(*a, from_queue);
  if (++quality_.lost_in_a_row == kLostProblem)
    problem(Error{Errc::kTimeout, "no ACK from the Crazyflie in " + std::to_string(kLostProblem) +
                                      " transfers (is it on, on this channel, rate and address?)"});
  if (quality_.lost_in_a_row >= static_cast<uint64_t>(kLostBeforeBackoff)) return wait_then_pump();
  pump();  // the same packet again, with the same safelink bits
}

void CrazyradioLink::on_ack(const cr::Ack& a, bool from_queue) {
  ++quality_.acked;
  quality_.retries += static_cast<uint64_t>(a.retries);
  if (a.power_detector) ++quality_.power_detected;
  quality_.lost_in_a_row = 0;
  if (phase_ == Phase::kSafelink) {
    if (cr::link::is_safelink_echo(a.payload)) {
      quality_.safelink = true;
      safelink_.start();
      phase_ = Phase::kRunning;
    } else if (++safelink_tries_ >= kSafelinkTries) {
      log::get("rigd")->warn("{}: the Crazyflie does not answer safelink; running without it", quality_.uri);
      phase_ = Phase::kRunning;
    }
    return pump();
  }
  if (from_queue && !queue_.empty()) queue_.pop_front();
  const bool fresh = quality_.safelink ? safelink_.accept(a) : !a.payload.empty();
  const bool data = fresh && !a.payload.empty() && !cr::link::is_link_layer(static_cast<uint8_t>(a.payload[0]));
  empty_in_a_row_ = data ? 0 : std::min(empty_in_a_row_ + 1, kEmptyBeforeBackoff);
  if (data) {
    if (auto p = protocols::crtp::parse(a.payload); p && on_packet_) on_packet_(*p);
  }
  pump();  // on_packet_ may have closed the link: pump() checks
}

void CrazyradioLink::count_outcome(bool acked) {
  constexpr uint32_t n = LinkQuality::kRecentTransfers;
  if (quality_.recent == n) recent_acked_ -= outcomes_[outcome_next_] ? 1 : 0;
  outcomes_[outcome_next_] = acked;
  outcome_next_ = (outcome_next_ + 1) % n;
  recent_acked_ += acked ? 1 : 0;
  quality_.recent = std::min(quality_.recent + 1, n);
  quality_.recent_ack_rate = static_cast<double>(recent_acked_) / quality_.recent;
}

void CrazyradioLink::problem(Error e) {
  if (on_problem_) on_problem_(Error{e.code, quality_.uri + ": " + e.message});
}

void CrazyradioLink::close() {
  if (!open_ && phase_ == Phase::kClosed) return;
  open_ = false;
  phase_ = Phase::kClosed;
  busy_ = waiting_ = false;
  backoff_.cancel();
  queue_.clear();
  quality_.safelink = false;
  dongle_->close();
}

}  // namespace rig::devices
