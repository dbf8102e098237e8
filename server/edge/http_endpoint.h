// The daemon's small HTTP side (Boost.Beast, one thread): GET /metrics (Prometheus text),
// GET /healthz (200 once the model is loaded and warmed up, 503 before and while shutting
// down; for probes that cannot speak gRPC health). One request per connection.
#pragma once

#include <boost/asio.hpp>

#include <atomic>
#include <functional>
#include <string>
#include <thread>

namespace fisherposer::server {

class HttpEndpoint {
 public:
  HttpEndpoint(const std::string& address, uint16_t port, std::function<std::string()> metrics_text,
               std::function<bool()> ready);
  ~HttpEndpoint();
  uint16_t port() const { return port_; }
  void Stop();

 private:
  void Accept();

  boost::asio::io_context io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  std::function<std::string()> metrics_text_;
  std::function<bool()> ready_;
  uint16_t port_ = 0;
  std::thread thread_;
};

}  // namespace fisherposer::server
