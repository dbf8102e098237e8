#include "server/cluster/cluster_node.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include "server/cluster/directory_heartbeat.h"
#include "server/cluster/nats_connection.h"
#include "server/cluster/pose_bus.h"
#include "server/net/secure_random.h"

namespace fisherposer::server::cluster {

std::string DefaultDaemonId() {
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0 || !host[0])
    std::snprintf(host, sizeof host, "daemon");
  const auto suffix = SecureRandomArray<4>();
  return std::string(host) + "-" + ToHex(suffix.data(), suffix.size());
}

ClusterNode::ClusterNode(ClusterOptions options, PoseHub& hub, MetricsRegistry& metrics,
                         const Clock& clock, LocalSessions local_sessions)
    : options_(std::move(options)),
      daemon_id_(options_.daemon_id.empty() ? DefaultDaemonId() : options_.daemon_id),
      hub_(hub),
      clock_(clock),
      local_sessions_(std::move(local_sessions)),
      directory_(daemon_id_, static_cast<uint64_t>(options_.directory_ttl_s * 1e9)),
      reconnects_(metrics.GetCounter("fisherposer_cluster_connects_total",
                                     "Connections to NATS made (the first and every reconnect)")),
      remote_ended_(metrics.GetCounter(
          "fisherposer_cluster_remote_sessions_ended_total",
          "Remote sessions ended by their daemon's leave or silence (end markers sent here)")) {
  auto log = spdlog::get("net");
  NatsConnection::Events events;
  events.connected = [this, log] {
    reconnects_.Inc();
    const bool again = ever_connected_.exchange(true);
    log->info("cluster: {} NATS {} as {}", again ? "reconnected to" : "connected to",
              options_.nats_url, daemon_id_);
    if (auto* h = heartbeat_ready_.load()) h->AnnounceSoon();
  };
  events.disconnected = [this, log] {
    if (stopped_) return;  // our own close
    log->warn("cluster: lost NATS {}; serving local sessions, reconnecting", options_.nats_url);
  };
  nats_ = std::make_unique<NatsConnection>(options_, daemon_id_, std::move(events));
  bus_ = std::make_unique<PoseBus>(*nats_, hub_, directory_, daemon_id_, metrics);
  heartbeat_ = std::make_unique<DirectoryHeartbeat>(
      *nats_, directory_, options_, daemon_id_, clock_, local_sessions_,
      [this](const std::vector<RemoteSession>& gone) { EndRemote(gone); });
  metrics.AddGauge("fisherposer_cluster_connected", "1 while connected to NATS",
                   [this] { return connected() ? 1.0 : 0.0; });
  metrics.AddGauge("fisherposer_cluster_remote_daemons", "Other daemons in the directory",
                   [this] { return static_cast<double>(directory_.daemon_count()); });
  metrics.AddGauge("fisherposer_cluster_remote_sessions", "Sessions of other daemons",
                   [this] { return static_cast<double>(directory_.session_count()); });
  metrics.AddGauge("fisherposer_cluster_subscriptions",
                   "NATS pose subscriptions (rooms and sessions local subscribers watch)",
                   [this] { return static_cast<double>(bus_->subscription_count()); });
  metrics.AddGauge("fisherposer_cluster_slow_consumer_dropped",
                   "Remote poses lost to the bounded NATS pending queues",
                   [this] { return static_cast<double>(bus_->slow_consumer_dropped()); });
}

ClusterNode::~ClusterNode() {
  Stop();
  // Also for a node never started: once Close returns, libnats runs no more callbacks into
  // this node (before, a late "disconnected" could run on a destroyed node and crash).
  stopped_ = true;
  nats_->Close();
}

void ClusterNode::Start() {
  if (started_.exchange(true)) return;
  // The bus publishes local poses only (local_only: it is no interest of its own).
  SubscriptionFilter all;
  all.everyone = true;
  all.local_only = true;
  all.end_markers = true;  // a local close reaches remote subscribers at once
  bus_sink_ = std::shared_ptr<PoseBus>(bus_.get(), [](PoseBus*) {});
  bus_token_ = hub_.Add(all, bus_sink_);
  hub_.SetInterestListener(
      [this](const SubscriptionFilter& f, bool added) { bus_->OnInterest(f, added); });
  heartbeat_->Start();
  heartbeat_ready_ = heartbeat_.get();
}

void ClusterNode::Stop() {
  if (!started_ || stopped_.exchange(true)) return;
  heartbeat_ready_ = nullptr;
  heartbeat_->Stop(true);
  hub_.SetInterestListener(nullptr);
  hub_.Remove(bus_token_);
  bus_->UnsubscribeAll();  // while the connection is up
  nats_->Flush(1000);
  nats_->Close();
  spdlog::get("net")->info("cluster: {} left", daemon_id_);
}

bool ClusterNode::connected() const { return nats_->connected(); }

std::optional<RemoteSession> ClusterNode::Find(const std::string& session_id) const {
  return directory_.Find(session_id);
}

std::vector<RemoteSession> ClusterNode::List() const { return directory_.List(); }

void ClusterNode::EndRemote(const std::vector<RemoteSession>& gone) {
  for (const auto& s : gone) {
    bus_->Forget(s.session_id);
    auto marker = std::make_shared<PoseResult>();
    marker->session_id = s.session_id;
    marker->room = s.room;
    marker->origin = s.daemon_id.empty() ? "unknown" : s.daemon_id;
    marker->session_ended = true;
    marker->published_ns = clock_.NowNs();
    hub_.Publish(marker);
    remote_ended_.Inc();
  }
}

}  // namespace fisherposer::server::cluster
