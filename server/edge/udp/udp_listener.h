// The UDP tracker path: one Asio socket on its own thread. Each datagram is authenticated
// (HMAC-SHA256 under the session secret) before anything in it is trusted, then checked
// against the session's anti-replay window (only then does it count as activity), parsed and
// ingested like a gRPC frame. Garbage,
// bad MACs, replays and floods are counted by reason and dropped; none reaches the model.
#pragma once

#include <boost/asio.hpp>

#include <array>
#include <string>
#include <thread>

#include "server/edge/recording/ingress_recording.h"
#include "server/tracking_core.h"

namespace fisherposer::server {

class UdpListener {
 public:
  // recorder may be null (no recording); monitor may be null (each datagram is a unit of
  // work there, under "udp").
  UdpListener(TrackingCore& core, const std::string& address, uint16_t port,
              IngressRecorder* recorder = nullptr, StallMonitor* monitor = nullptr);
  ~UdpListener();
  uint16_t port() const { return port_; }
  void Stop();

 private:
  void Receive();
  void Handle(size_t bytes);

  TrackingCore& core_;
  IngressRecorder* recorder_;
  StallMonitor* monitor_;
  boost::asio::io_context io_;
  boost::asio::ip::udp::socket socket_;
  boost::asio::ip::udp::endpoint sender_;
  std::array<char, 2048> buffer_{};
  uint16_t port_ = 0;
  std::thread thread_;
  Counter& datagrams_;
};

}  // namespace fisherposer::server
