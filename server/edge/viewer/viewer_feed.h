// The web viewer's live feed: one WebSocket per open page (Boost.Beast), each a PoseSink on
// the hub with its own filter (a room, or every session). Poses are queued per viewer and the
// oldest dropped when a page falls behind, so a slow browser never slows the pipeline; the
// JSON is written on the HTTP thread, not on the workers. Pages only listen: what they send
// is read (to see pings and closes) and ignored.
#pragma once

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/http.hpp>

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "server/metrics/metrics_registry.h"
#include "server/publish/pose_hub.h"

namespace fisherposer::server {

struct ViewerFeedOptions {
  size_t max_clients = 16;
  size_t queue = 30;  // poses per viewer before the oldest are dropped
  ConfidenceThresholds thresholds;
};

class ViewerConnection;

class ViewerFeed {
 public:
  ViewerFeed(PoseHub& hub, ViewerFeedOptions options, MetricsRegistry& metrics);
  ~ViewerFeed();

  bool Full() const;
  // Takes over a connection whose request asked for a WebSocket upgrade (on the HTTP thread).
  // An empty room means every session; `hold` lives as long as the viewer's connection (the
  // HTTP endpoint counts its connections with it).
  void Accept(boost::asio::ip::tcp::socket socket,
              boost::beast::http::request<boost::beast::http::string_body> request,
              const std::string& room, std::shared_ptr<void> hold = nullptr);
  // Unsubscribes every viewer and sends each a close frame ("going away"); call before the
  // HTTP thread stops. Returns once they are closed or after `grace_ms`.
  void Stop(int grace_ms = 500);
  size_t clients() const;

 private:
  friend class ViewerConnection;
  void Subscribed(const std::shared_ptr<ViewerConnection>& c);
  void Closed(ViewerConnection* c);

  PoseHub& hub_;
  const ViewerFeedOptions options_;
  Counter& connections_total_;
  Counter& dropped_total_;
  std::shared_ptr<std::atomic<int64_t>> open_;  // read by the gauge
  mutable std::mutex mu_;
  struct Entry {
    std::weak_ptr<ViewerConnection> connection;
    ViewerConnection* raw;
    PoseHub::Token token;
  };
  std::vector<Entry> entries_;
  size_t pending_ = 0;  // accepted, handshake not finished
  bool stopped_ = false;
};

}  // namespace fisherposer::server
