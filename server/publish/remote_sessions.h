// What the edge may ask of the cluster about sessions served by other daemons (implemented by
// server/cluster/; absent without a cluster). Protobuf- and NATS-free.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "server/net/sha256.h"

namespace fisherposer::server {

struct RemoteSession {
  std::string session_id, room, daemon_id;
  Sha256Digest token_sha256{};  // of the session_token, to check a subscriber's ownership
};

class RemoteSessions {
 public:
  virtual ~RemoteSessions() = default;
  virtual const std::string& daemon_id() const = 0;
  // Sessions of other daemons, as last announced and not yet expired.
  virtual std::optional<RemoteSession> Find(const std::string& session_id) const = 0;
  virtual std::vector<RemoteSession> List() const = 0;
};

}  // namespace fisherposer::server
