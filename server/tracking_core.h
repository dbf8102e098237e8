// The daemon's transport-independent core: the session table, per-session ingest, the
// inference workers and the pose hub, with their metrics. The gRPC service and the UDP
// listener are thin edges over it (protobuf stays there); tests drive it directly too.
#pragma once

#include <array>
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "model/fisherposer_network.h"
#include "server/inference/worker_pool.h"
#include "server/metrics/metrics_registry.h"
#include "server/net/udp_datagram.h"
#include "server/publish/pose_hub.h"
#include "server/session/clock.h"
#include "server/session/live_sessions.h"

namespace fisherposer::server {

struct TrackingCoreOptions {
  LiveSessionOptions session;
  WorkerPoolOptions workers;
  size_t max_sessions = 256;
  double idle_timeout_s = 30.0;
};

class TrackingCore {
 public:
  TrackingCore(const TrackingCoreOptions& options,
               const std::function<FisherPoserNetwork()>& make_replica, const Clock& clock,
               MetricsRegistry& metrics);
  ~TrackingCore();

  void Start();  // warms the replicas up and starts the workers
  void Stop();   // finishes queued work; later ingests are dropped

  // nullptr when the table is full.
  LiveSessionHandle Open(const std::string& room, float user_height_m);
  // nullptr for an unknown session or a wrong secret.
  LiveSessionHandle Resume(const std::string& id, const SessionSecret& secret);
  // False when the session was not open (already closed or reaped).
  bool Close(const std::string& id);
  // Closes every session idle past the timeout; returns how many.
  size_t ReapIdle();
  // Called with the id of every session released, closed or reaped (set before serving).
  void OnRelease(std::function<void(const std::string& id)> listener) {
    on_release_ = std::move(listener);
  }
  LiveSessionHandle Touch(const std::string& id) { return sessions_.Touch(id); }
  LiveSessionHandle Find(const std::string& id) const { return sessions_.Find(id); }

  // One OpenXR sample of an open session. Returns the drop reason (also counted) or empty
  // when accepted.
  std::string_view Ingest(const LiveSessionHandle& session, TrackerSample sample,
                          uint64_t received_ns);
  // Counts a drop that happened before a session was involved (e.g. a bad datagram).
  void CountDrop(std::string_view reason);

  PoseHub& hub() { return hub_; }
  MetricsRegistry& metrics() { return metrics_; }
  const Clock& clock() const { return clock_; }
  size_t session_count() const { return sessions_.size(); }
  uint64_t released() const { return released_.value(); }
  int window() const { return options_.session.window; }

 private:
  void Release(const LiveSessionHandle& h, const char* why);
  void Publish(const SharedPoseResult& pose);
  void CountSkipped(uint64_t n);

  TrackingCoreOptions options_;
  const Clock& clock_;
  MetricsRegistry& metrics_;
  LiveSessionRegistry sessions_;
  PoseHub hub_;
  WorkerPool workers_;
  std::atomic<bool> stopped_{false};
  std::function<void(const std::string&)> on_release_;
  Counter &opened_, &released_, &samples_in_, &samples_accepted_, &poses_out_, &deliveries_,
      &skipped_;
  Histogram& latency_;
};

}  // namespace fisherposer::server
