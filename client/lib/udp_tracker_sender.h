// Sends tracker frames to the daemon's UDP port in the authenticated datagram format
// (server/net/udp_datagram.h) under the session secret from OpenSession.
#pragma once

#include <boost/asio.hpp>

#include <string>

#include "client/lib/tracking_client.h"

namespace fisherposer::client {

class UdpTrackerSender {
 public:
  UdpTrackerSender(const std::string& host, uint16_t port, const SessionTicket& ticket);
  // False when the frame does not fit a datagram or the socket refused it.
  bool Send(const v1::TrackerFrame& frame);
  // Sends raw bytes (tests use it for garbage and replays).
  void SendRaw(const std::string& bytes);
  std::string Encode(const v1::TrackerFrame& frame) const;

 private:
  boost::asio::io_context io_;
  boost::asio::ip::udp::socket socket_;
  boost::asio::ip::udp::endpoint server_;
  SessionTicket ticket_;
};

}  // namespace fisherposer::client
