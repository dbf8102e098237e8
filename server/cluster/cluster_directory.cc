#include "server/cluster/cluster_directory.h"

namespace fisherposer::server::cluster {
namespace {
constexpr size_t kEndedRemembered = 65536;
}

ClusterDirectory::ClusterDirectory(std::string self_id, uint64_t ttl_ns)
    : self_(std::move(self_id)), ttl_ns_(ttl_ns) {}

void ClusterDirectory::RememberEnded(const std::string& id) {
  if (!ended_.insert(id).second) return;
  ended_order_.push_back(id);
  if (ended_order_.size() > kEndedRemembered) {
    ended_.erase(ended_order_.front());
    ended_order_.pop_front();
  }
}

std::vector<RemoteSession> ClusterDirectory::Apply(const Announcement& a, uint64_t now_ns) {
  std::vector<RemoteSession> gone;
  if (a.daemon_id == self_ || a.daemon_id.empty()) return gone;
  std::lock_guard<std::mutex> lock(mu_);
  auto it = daemons_.find(a.daemon_id);
  if (it != daemons_.end() && it->second.run == a.run && a.sequence <= it->second.sequence)
    return gone;  // older than what we have
  Daemon& d = daemons_[a.daemon_id];
  std::map<std::string, RemoteSession> now;
  if (!a.leaving)
    for (const auto& s : a.sessions)
      if (!ended_.count(s.session_id)) now[s.session_id] = s;
  for (auto& [id, s] : d.sessions)
    if (!now.count(id)) {
      gone.push_back(s);
      RememberEnded(id);
    }
  if (a.leaving) {
    daemons_.erase(a.daemon_id);
    return gone;
  }
  d.run = a.run;
  d.sequence = a.sequence;
  d.last_seen_ns = now_ns;
  d.sessions = std::move(now);
  for (auto& [id, s] : d.sessions) s.daemon_id = a.daemon_id;
  return gone;
}

std::vector<RemoteSession> ClusterDirectory::Expire(uint64_t now_ns) {
  std::vector<RemoteSession> gone;
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = daemons_.begin(); it != daemons_.end();) {
    if (now_ns > it->second.last_seen_ns && now_ns - it->second.last_seen_ns > ttl_ns_) {
      for (auto& [id, s] : it->second.sessions) {
        gone.push_back(s);
        RememberEnded(id);
      }
      it = daemons_.erase(it);
    } else {
      ++it;
    }
  }
  return gone;
}

bool ClusterDirectory::MarkEnded(const std::string& session_id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (ended_.count(session_id)) return false;
  RememberEnded(session_id);
  for (auto& [daemon, d] : daemons_) d.sessions.erase(session_id);
  return true;
}

std::optional<RemoteSession> ClusterDirectory::Find(const std::string& session_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& [daemon, d] : daemons_) {
    auto it = d.sessions.find(session_id);
    if (it != d.sessions.end()) return it->second;
  }
  return std::nullopt;
}

std::vector<RemoteSession> ClusterDirectory::List() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<RemoteSession> out;
  for (const auto& [daemon, d] : daemons_)
    for (const auto& [id, s] : d.sessions) out.push_back(s);
  return out;
}

size_t ClusterDirectory::daemon_count() const {
  std::lock_guard<std::mutex> lock(mu_);
  return daemons_.size();
}

size_t ClusterDirectory::session_count() const {
  std::lock_guard<std::mutex> lock(mu_);
  size_t n = 0;
  for (const auto& [daemon, d] : daemons_) n += d.sessions.size();
  return n;
}

}  // namespace fisherposer::server::cluster
