#include "client/lib/udp_tracker_sender.h"

#include "server/net/udp_datagram.h"

namespace fisherposer::client {
namespace asio = boost::asio;

UdpTrackerSender::UdpTrackerSender(const std::string& host, uint16_t port,
                                   const SessionTicket& ticket)
    : socket_(io_), ticket_(ticket) {
  asio::ip::udp::resolver resolver(io_);
  server_ = *resolver.resolve(asio::ip::udp::v4(), host, std::to_string(port)).begin();
  socket_.open(asio::ip::udp::v4());
}

std::string UdpTrackerSender::Encode(const v1::TrackerFrame& frame) const {
  return server::EncodeUdpDatagram(ticket_.id, frame.sequence(), frame.SerializeAsString(),
                                   ticket_.secret);
}

bool UdpTrackerSender::Send(const v1::TrackerFrame& frame) {
  const std::string bytes = Encode(frame);
  if (bytes.size() > server::kUdpMaxDatagram) return false;
  boost::system::error_code ec;
  socket_.send_to(asio::buffer(bytes), server_, 0, ec);
  return !ec;
}

void UdpTrackerSender::SendRaw(const std::string& bytes) {
  boost::system::error_code ec;
  socket_.send_to(asio::buffer(bytes), server_, 0, ec);
}

}  // namespace fisherposer::client
