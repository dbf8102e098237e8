// Fan-out of solved poses to subscribers: each subscriber is a sink with a filter (a set of
// session ids, a room, or everyone); Publish hands every matching sink the same shared result.
// Sinks must not block (the gRPC edge queues into a bounded drop-oldest buffer), so a slow
// subscriber can never slow the pipeline or other subscribers.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <set>
#include <shared_mutex>
#include <string>
#include <vector>

#include "server/publish/pose_result.h"

namespace fisherposer::server {

class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual void Deliver(const SharedPoseResult& pose) = 0;  // never blocks
};

struct SubscriptionFilter {
  std::set<std::string> session_ids;  // match these sessions...
  std::string room;                   // ...or everyone in this room (when non-empty)
  bool everyone = false;              // ...or every session (operator views)
  bool Matches(const PoseResult& p) const {
    return everyone || session_ids.count(p.session_id) > 0 || (!room.empty() && p.room == room);
  }
};

class PoseHub {
 public:
  using Token = uint64_t;
  Token Add(SubscriptionFilter filter, std::shared_ptr<PoseSink> sink);
  void Remove(Token token);
  // Returns the number of sinks the pose went to.
  size_t Publish(const SharedPoseResult& pose) const;
  size_t size() const;

 private:
  struct Entry {
    Token token;
    SubscriptionFilter filter;
    std::shared_ptr<PoseSink> sink;
  };
  mutable std::shared_mutex mu_;
  std::vector<Entry> entries_;
  Token next_ = 1;
};

}  // namespace fisherposer::server
