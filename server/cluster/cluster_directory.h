// The cluster's session directory as one daemon sees it: every other daemon announces its whole
// session list each heartbeat; a daemon silent past the TTL, or one that says it is leaving, is
// gone with its sessions. Each session that disappears is reported once (for its end marker),
// whether by an end marker that came over the bus, by an announcement that no longer lists it,
// or by the expiry of its daemon. Pure logic (no NATS, no clock of its own); thread-safe.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "server/publish/remote_sessions.h"

namespace fisherposer::server::cluster {

struct Announcement {
  std::string daemon_id;
  uint64_t run = 0;       // random per daemon run: a restart under the same id is a new run
  uint64_t sequence = 0;  // per run, increasing
  std::vector<RemoteSession> sessions;
  bool leaving = false;
};

class ClusterDirectory {
 public:
  ClusterDirectory(std::string self_id, uint64_t ttl_ns);

  // Returns the sessions that ended with it (no longer listed, or the daemon left). Our own
  // announcements, and older ones of a run, change nothing.
  std::vector<RemoteSession> Apply(const Announcement& a, uint64_t now_ns);
  // Daemons silent past the TTL: forgotten, and their sessions returned.
  std::vector<RemoteSession> Expire(uint64_t now_ns);
  // An end marker for this session came over the bus: forget it. False when it had ended
  // already (a duplicate: no second marker).
  bool MarkEnded(const std::string& session_id);

  std::optional<RemoteSession> Find(const std::string& session_id) const;
  std::vector<RemoteSession> List() const;
  size_t daemon_count() const;
  size_t session_count() const;

 private:
  struct Daemon {
    uint64_t run = 0, sequence = 0, last_seen_ns = 0;
    std::map<std::string, RemoteSession> sessions;
  };
  void RememberEnded(const std::string& id);  // under mu_

  const std::string self_;
  const uint64_t ttl_ns_;
  mutable std::mutex mu_;
  std::map<std::string, Daemon> daemons_;
  // Recently ended ids, so that a late announcement or marker does not bring them back.
  std::set<std::string> ended_;
  std::deque<std::string> ended_order_;
};

}  // namespace fisherposer::server::cluster
