#include <boost/asio/ip/address.hpp>

#include "rig/devices/crtp_link.hpp"
#include "rig/log/log.hpp"

namespace rig::devices {
using boost::asio::ip::udp;

UdpCrtpLink::UdpCrtpLink(boost::asio::io_context& io, const std::string& host, uint16_t port)
    : sock_(io), peer_(boost::asio::ip::make_address(host), port), trace_(log::get("crazyflie")) {}

UdpCrtpLink::~UdpCrtpLink() {
  *alive_ = false;
  close();
}

Status UdpCrtpLink::open(OnPacket on_packet, OnProblem on_problem) {
  boost::system::error_code ec;
  sock_.open(udp::v4(), ec);
  if (!ec) sock_.connect(peer_, ec);
  if (ec) {
    sock_.close(ec);
    return Error{Errc::kPermanent, "UDP socket: " + ec.message()};
  }
  on_packet_ = std::move(on_packet);
  on_problem_ = std::move(on_problem);
  receive();
  return ok_status();
}

void UdpCrtpLink::send(const protocols::crtp::Packet& p) {
  if (!sock_.is_open()) return;
  auto b = std::make_shared<std::string>(p.bytes());
  log::trace_bytes(*trace_, "tx", *b);
  sock_.async_send(boost::asio::buffer(*b), [b](boost::system::error_code, std::size_t) {});
}

void UdpCrtpLink::receive() {
  sock_.async_receive(boost::asio::buffer(buf_), [this, alive = alive_](boost::system::error_code ec, std::size_t n) {
    if (!*alive || ec == boost::asio::error::operation_aborted || !sock_.is_open()) return;
    if (ec == boost::asio::error::connection_refused) {
      // ICMP port unreachable from an earlier send: nobody listens yet; keep listening.
      if (on_problem_) {
        on_problem_(Error{Errc::kDisconnected,
                          "nothing listens at " + peer_.address().to_string() + ":" + std::to_string(peer_.port())});
      }
    } else if (!ec) {
      log::trace_bytes(*trace_, "rx", std::string_view(buf_.data(), n));
      if (auto p = protocols::crtp::parse(std::string_view(buf_.data(), n)); p && on_packet_) on_packet_(*p);
    }
    receive();
  });
}

void UdpCrtpLink::close() {
  boost::system::error_code ec;
  sock_.close(ec);
}

}  // namespace rig::devices
