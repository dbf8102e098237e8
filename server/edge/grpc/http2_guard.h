// A front for the gRPC server that bounds what one HTTP/2 connection can make it do, whatever
// gRPC's version. Debian 12's gRPC (1.51) predates the fix for HTTP/2 rapid reset
// (CVE-2023-44487): a client that opens streams and cancels them at once makes it allocate
// without bound. The guard owns the public gRPC port, relays each connection's bytes
// unchanged to gRPC on a loopback port, and follows the frames (http2_frame_scanner.h):
//   - new streams, stream resets and control frames (SETTINGS, PING, PRIORITY, empty DATA;
//     not WINDOW_UPDATE, which a client streaming fast sends often) are each rate limited per
//     connection (token buckets); a connection over
//     a limit gets GOAWAY (ENHANCE_YOUR_CALM) and is closed, which makes gRPC drop every call
//     of it at once; each end is counted by limit;
//   - connections are capped in total and per client address, and an address one of whose
//     connections was ended is refused new ones for abuse_cooldown (reconnecting for a fresh
//     burst is the attack's next move); IPv6 addresses count by their /64;
//   - anything that is not HTTP/2 ends the connection.
// Memory: two fixed 16 KiB buffers per connection, and reading stops while a write is
// pending, so a slow peer holds back its own stream instead of queuing bytes here.
// gRPC sees the guard's loopback address as each call's peer; ClientPeer() maps it back to
// the client's own (ownership and per-client limits use that).
#pragma once

#include <boost/asio.hpp>

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "server/metrics/metrics_registry.h"

namespace fisherposer::server {

struct Http2GuardOptions {
  std::string listen_host = "127.0.0.1";
  uint16_t listen_port = 0;
  uint16_t upstream_port = 0;  // gRPC's own port on 127.0.0.1
  size_t max_connections = 1024;
  size_t max_connections_per_address = 64;
  double max_new_streams_per_s = 1000;  // sustained; bursts of twice as many
  double max_resets_per_s = 100;
  double max_control_frames_per_s = 1000;
  std::chrono::milliseconds abuse_cooldown{10000};
};

class Http2Guard {
 public:
  Http2Guard(Http2GuardOptions options, MetricsRegistry& metrics);
  ~Http2Guard();
  uint16_t port() const { return port_; }
  // gRPC's peer string of a call ("ipv4:127.0.0.1:PORT") -> the client's ("ipv4:A.B.C.D:P"),
  // or the peer unchanged when it did not come through the guard.
  std::string ClientPeer(const std::string& grpc_peer) const;
  void Stop();

  class Connection;

 private:
  void Accept();
  friend class Connection;
  void Register(uint16_t upstream_local_port, const std::string& client_peer);
  void Unregister(uint16_t upstream_local_port, const std::string& client_address);
  void Penalize(const std::string& client_address);

  const Http2GuardOptions options_;
  boost::asio::io_context io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  uint16_t port_ = 0;
  Counter& refused_total_;
  Counter& refused_per_address_;
  Counter& refused_cooldown_;
  Counter& ended_streams_;
  Counter& ended_resets_;
  Counter& ended_control_;
  Counter& ended_not_http2_;
  mutable std::mutex mu_;
  std::map<uint16_t, std::string> peers_;      // upstream local port -> client peer
  std::map<std::string, size_t> per_address_;  // client address -> connections
  std::map<std::string, std::chrono::steady_clock::time_point> cooldown_;  // -> refused until
  size_t open_ = 0;
  std::set<std::weak_ptr<Connection>, std::owner_less<std::weak_ptr<Connection>>> live_;
  std::thread thread_;
  std::atomic<bool> stopped_{false};
};

}  // namespace fisherposer::server
