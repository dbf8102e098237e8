#include "server/cluster/pose_bus.h"

#include <spdlog/spdlog.h>

#include "fisherposer/v1/tracking.pb.h"
#include "server/cluster/subject_names.h"
#include "server/edge/wire/proto_conversion.h"

namespace fisherposer::server::cluster {
namespace {
constexpr size_t kSeenSessionsMax = 1 << 16;  // dedup state is cleared past this (bounded)
}

PoseBus::PoseBus(NatsConnection& nats, PoseHub& hub, ClusterDirectory& directory,
                 std::string daemon_id, MetricsRegistry& metrics)
    : nats_(nats),
      hub_(hub),
      directory_(directory),
      daemon_id_(std::move(daemon_id)),
      published_(metrics.GetCounter("fisherposer_cluster_published_total",
                                    "Poses and end markers published to the cluster")),
      unpublished_(metrics.GetCounter(
          "fisherposer_cluster_unpublished_total",
          "Poses that could not be published (NATS down and its reconnect buffer full)")),
      received_(metrics.GetCounter("fisherposer_cluster_received_total",
                                   "Poses and end markers received from other daemons")),
      duplicates_(metrics.GetCounter(
          "fisherposer_cluster_duplicates_total",
          "Remote poses that arrived again (overlapping subscriptions) or out of order, dropped")),
      malformed_(metrics.GetCounter("fisherposer_cluster_malformed_total",
                                    "Cluster messages that did not parse, dropped")) {}

PoseBus::~PoseBus() { UnsubscribeAll(); }

void PoseBus::UnsubscribeAll() {
  std::map<std::string, Interest> gone;
  {
    std::lock_guard<std::mutex> lock(subs_mu_);
    closed_ = true;
    gone.swap(subs_);
  }
  gone.clear();  // unsubscribes, outside the lock; no handler runs after this
}

void PoseBus::Deliver(const SharedPoseResult& pose) {
  if (!pose->origin.empty()) return;  // never republish what came from the cluster
  v1::PoseFrame frame;
  ToProto(*pose, &frame);
  if (nats_.Publish(PoseSubject(pose->room, pose->session_id), frame.SerializeAsString()))
    published_.Inc();
  else
    unpublished_.Inc();
}

void PoseBus::OnInterest(const SubscriptionFilter& f, bool added) {
  if (f.local_only) return;
  if (f.everyone) Want(AllPoseSubjects(), added);
  if (!f.room.empty()) Want(RoomSubjects(f.room), added);
  for (const auto& id : f.session_ids) Want(SessionSubjects(id), added);
}

void PoseBus::Want(const std::string& subject, bool add) {
  std::unique_ptr<NatsConnection::Subscription> gone;  // unsubscribed outside the lock
  {
    std::lock_guard<std::mutex> lock(subs_mu_);
    if (closed_) return;
    Interest& i = subs_[subject];
    if (add) {
      if (i.count++ == 0)
        i.sub = nats_.Subscribe(subject, [this](const NatsMessage& m) { OnMessage(m); });
      if (!i.sub)
        spdlog::get("net")->warn("cluster: cannot subscribe to {} (connection closed)", subject);
      return;
    }
    if (i.count > 0 && --i.count > 0) return;
    gone = std::move(i.sub);
    subs_.erase(subject);
  }
}

void PoseBus::Forget(const std::string& session_id) {
  std::lock_guard<std::mutex> lock(seen_mu_);
  last_published_ns_.erase(session_id);
}

void PoseBus::OnMessage(const NatsMessage& m) {
  const auto names = ParsePoseSubject(m.subject);
  v1::PoseFrame frame;
  if (!names || !frame.ParseFromArray(m.data, m.size) || frame.session_id() != names->session) {
    malformed_.Inc();
    return;
  }
  if (m.origin == daemon_id_) return;  // our own (no-echo makes this rare)
  received_.Inc();
  auto pose = std::make_shared<PoseResult>();
  if (!FromProto(frame, pose.get())) {
    malformed_.Inc();
    return;
  }
  pose->room = names->room;
  pose->origin = m.origin.empty() ? "unknown" : m.origin;
  if (pose->session_ended) {
    if (!directory_.MarkEnded(pose->session_id)) {
      duplicates_.Inc();
      return;
    }
    Forget(pose->session_id);
  } else {
    std::lock_guard<std::mutex> lock(seen_mu_);
    if (last_published_ns_.size() > kSeenSessionsMax) last_published_ns_.clear();
    uint64_t& last = last_published_ns_[pose->session_id];
    if (pose->published_ns <= last) {  // the origin publishes a session's poses in order
      duplicates_.Inc();
      return;
    }
    last = pose->published_ns;
  }
  hub_.Publish(pose);
}

size_t PoseBus::subscription_count() const {
  std::lock_guard<std::mutex> lock(subs_mu_);
  return subs_.size();
}

uint64_t PoseBus::slow_consumer_dropped() const {
  std::lock_guard<std::mutex> lock(subs_mu_);
  uint64_t n = 0;
  for (const auto& [subject, i] : subs_)
    if (i.sub) n += i.sub->dropped();
  return n;
}

}  // namespace fisherposer::server::cluster
