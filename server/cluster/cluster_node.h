// The daemon's membership of a cluster (on when cluster.nats_url is set): one NATS connection,
// the pose bus on the daemon's hub, and the directory heartbeats. Serving never waits for NATS:
// Start returns at once and the link connects, reconnects and resubscribes in the background
// while local sessions are served; what cannot be published meanwhile is counted. Remote
// sessions that end (a close on their daemon, its graceful leave, or its silence past the TTL)
// reach local subscribers as end markers.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "server/cluster/cluster_directory.h"
#include "server/cluster/cluster_options.h"
#include "server/metrics/metrics_registry.h"
#include "server/publish/pose_hub.h"
#include "server/publish/remote_sessions.h"
#include "server/session/clock.h"

namespace fisherposer::server::cluster {

class NatsConnection;
class PoseBus;
class DirectoryHeartbeat;

class ClusterNode final : public RemoteSessions {
 public:
  using LocalSessions = std::function<std::vector<RemoteSession>()>;
  // Throws std::runtime_error for options libnats rejects.
  ClusterNode(ClusterOptions options, PoseHub& hub, MetricsRegistry& metrics, const Clock& clock,
              LocalSessions local_sessions);
  ~ClusterNode() override;

  void Start();
  // Graceful: announces that this daemon leaves (its sessions end at once elsewhere), sends
  // what is buffered (up to 1 s), disconnects. Idempotent.
  void Stop();

  bool connected() const;
  const std::string& daemon_id() const override { return daemon_id_; }
  std::optional<RemoteSession> Find(const std::string& session_id) const override;
  std::vector<RemoteSession> List() const override;

 private:
  void EndRemote(const std::vector<RemoteSession>& gone);

  const ClusterOptions options_;
  const std::string daemon_id_;
  PoseHub& hub_;
  const Clock& clock_;
  LocalSessions local_sessions_;
  ClusterDirectory directory_;
  Counter &reconnects_, &remote_ended_;
  std::unique_ptr<NatsConnection> nats_;
  std::unique_ptr<PoseBus> bus_;
  std::shared_ptr<PoseBus> bus_sink_;  // the hub's view of bus_ (non-owning)
  std::unique_ptr<DirectoryHeartbeat> heartbeat_;
  std::atomic<DirectoryHeartbeat*> heartbeat_ready_{nullptr};  // for libnats' threads
  PoseHub::Token bus_token_ = 0;
  std::atomic<bool> started_{false}, stopped_{false}, ever_connected_{false};
};

// cluster.daemon_id when set, otherwise the host name and 4 random bytes.
std::string DefaultDaemonId();

}  // namespace fisherposer::server::cluster
