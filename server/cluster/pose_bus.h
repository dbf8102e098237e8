// Poses across daemons. As a hub sink (local poses only) it publishes every pose and end
// marker this daemon makes to fisherposer.v1.room.<room>.<session> (a PoseFrame, the daemon id
// in a header). As the hub's interest listener it subscribes to exactly what local subscribers
// ask for — a room, a session, or everything for operator views — reference-counted, so a room
// nobody here watches costs no traffic. Remote poses go into the same hub (and so into the same
// bounded per-subscriber queues) marked with their origin; our own never come back (no echo),
// and one that arrives twice through overlapping subscriptions is delivered once.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "server/cluster/cluster_directory.h"
#include "server/cluster/nats_connection.h"
#include "server/metrics/metrics_registry.h"
#include "server/publish/pose_hub.h"

namespace fisherposer::server::cluster {

class PoseBus final : public PoseSink {
 public:
  PoseBus(NatsConnection& nats, PoseHub& hub, ClusterDirectory& directory, std::string daemon_id,
          MetricsRegistry& metrics);
  ~PoseBus() override;

  void Deliver(const SharedPoseResult& pose) override;  // local: to NATS, never blocks
  void OnInterest(const SubscriptionFilter& filter, bool added);
  // Drops every NATS subscription (before the connection closes) and ignores later interest.
  void UnsubscribeAll();
  // Forget the dedup state of sessions that ended.
  void Forget(const std::string& session_id);

  size_t subscription_count() const;
  uint64_t slow_consumer_dropped() const;

 private:
  void Want(const std::string& subject, bool add);
  void OnMessage(const NatsMessage& m);

  NatsConnection& nats_;
  PoseHub& hub_;
  ClusterDirectory& directory_;
  const std::string daemon_id_;
  Counter &published_, &unpublished_, &received_, &duplicates_, &malformed_;
  mutable std::mutex subs_mu_;
  struct Interest {
    int count = 0;
    std::unique_ptr<NatsConnection::Subscription> sub;
  };
  std::map<std::string, Interest> subs_;
  bool closed_ = false;  // under subs_mu_
  std::mutex seen_mu_;
  std::unordered_map<std::string, uint64_t> last_published_ns_;  // per remote session
};

}  // namespace fisherposer::server::cluster
