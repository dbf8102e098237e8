#include "server/publish/pose_hub.h"

#include <algorithm>

namespace fisherposer::server {

PoseHub::Token PoseHub::Add(SubscriptionFilter filter, std::shared_ptr<PoseSink> sink) {
  std::unique_lock<std::shared_mutex> lock(mu_);
  const Token t = next_++;
  entries_.push_back({t, std::move(filter), std::move(sink)});
  return t;
}

void PoseHub::Remove(Token token) {
  std::unique_lock<std::shared_mutex> lock(mu_);
  entries_.erase(std::remove_if(entries_.begin(), entries_.end(),
                                [&](const Entry& e) { return e.token == token; }),
                 entries_.end());
}

size_t PoseHub::Publish(const SharedPoseResult& pose) const {
  std::shared_lock<std::shared_mutex> lock(mu_);
  size_t n = 0;
  for (const auto& e : entries_) {
    if (!e.filter.Matches(*pose)) continue;
    e.sink->Deliver(pose);
    ++n;
  }
  return n;
}

size_t PoseHub::size() const {
  std::shared_lock<std::shared_mutex> lock(mu_);
  return entries_.size();
}

}  // namespace fisherposer::server
