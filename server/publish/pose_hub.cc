#include "server/publish/pose_hub.h"

#include <algorithm>

namespace fisherposer::server {

PoseHub::Token PoseHub::Add(SubscriptionFilter filter, std::shared_ptr<PoseSink> sink) {
  std::lock_guard<std::mutex> interest(interest_mu_);
  Token t;
  {
    std::unique_lock<std::shared_mutex> lock(mu_);
    t = next_++;
    entries_.push_back({t, filter, std::move(sink)});
  }
  if (listener_) listener_(filter, true);
  return t;
}

void PoseHub::Remove(Token token) {
  std::lock_guard<std::mutex> interest(interest_mu_);
  SubscriptionFilter removed;
  bool found = false;
  {
    std::unique_lock<std::shared_mutex> lock(mu_);
    auto it = std::find_if(entries_.begin(), entries_.end(),
                           [&](const Entry& e) { return e.token == token; });
    if (it == entries_.end()) return;
    removed = std::move(it->filter);
    found = true;
    entries_.erase(it);
  }
  // Outside mu_: a listener may wait for a cluster handler that is publishing into this hub.
  if (found && listener_) listener_(removed, false);
}

void PoseHub::SetInterestListener(InterestListener listener) {
  std::lock_guard<std::mutex> interest(interest_mu_);
  listener_ = std::move(listener);
  if (!listener_) return;
  std::vector<SubscriptionFilter> present;
  {
    std::shared_lock<std::shared_mutex> lock(mu_);
    for (const auto& e : entries_) present.push_back(e.filter);
  }
  for (const auto& f : present) listener_(f, true);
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
