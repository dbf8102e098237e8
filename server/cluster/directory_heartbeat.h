// This daemon's part of the cluster directory: every heartbeat (and at once after each
// (re)connect) it announces its whole session list on fisherposer.v1.directory.<daemon>; it
// applies the other daemons' announcements to the directory and expires the silent ones. A
// graceful stop announces `leaving`. Sessions that disappear are handed to `on_ended` (for
// their end markers), each once.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "server/cluster/cluster_directory.h"
#include "server/cluster/cluster_options.h"
#include "server/cluster/nats_connection.h"
#include "server/session/clock.h"

namespace fisherposer::server::cluster {

class DirectoryHeartbeat {
 public:
  using LocalSessions = std::function<std::vector<RemoteSession>()>;
  using Ended = std::function<void(const std::vector<RemoteSession>&)>;
  DirectoryHeartbeat(NatsConnection& nats, ClusterDirectory& directory, const ClusterOptions& o,
                     std::string daemon_id, const Clock& clock, LocalSessions local,
                     Ended on_ended);
  ~DirectoryHeartbeat();

  void Start();
  void AnnounceSoon();  // e.g. after a reconnect
  // Announces `leaving` (when asked) and stops the thread.
  void Stop(bool leaving);

 private:
  void Loop();
  void Announce(bool leaving);
  void OnAnnouncement(const NatsMessage& m);

  NatsConnection& nats_;
  ClusterDirectory& directory_;
  const ClusterOptions options_;
  const std::string daemon_id_;
  const Clock& clock_;
  LocalSessions local_;
  Ended on_ended_;
  const uint64_t run_;
  uint64_t sequence_ = 0;  // the thread's (and Stop's after the join)
  std::unique_ptr<NatsConnection::Subscription> sub_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false, soon_ = false;
  std::thread thread_;
};

}  // namespace fisherposer::server::cluster
