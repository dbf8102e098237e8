#include "server/health/pose_gap_monitor.h"

#include <algorithm>

namespace fisherposer::server {

void PoseGapMonitor::SampleAccepted(const std::string& session_id, uint64_t now_ns) {
  std::lock_guard<std::mutex> lock(mu_);
  Times& t = sessions_[session_id];
  if (t.first_unserved_ns == 0) t.first_unserved_ns = now_ns;
  t.last_sample_ns = now_ns;
}

void PoseGapMonitor::PosePublished(const std::string& session_id, uint64_t) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = sessions_.find(session_id);
  if (it != sessions_.end()) it->second.first_unserved_ns = 0;
}

void PoseGapMonitor::Forget(const std::string& session_id) {
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(session_id);
}

uint64_t PoseGapMonitor::LongestGapNs(uint64_t now_ns, uint64_t still_sending_ns) const {
  std::lock_guard<std::mutex> lock(mu_);
  uint64_t longest = 0;
  for (const auto& [id, t] : sessions_) {
    if (t.first_unserved_ns == 0 || now_ns - t.last_sample_ns > still_sending_ns) continue;
    longest = std::max(longest, now_ns - t.first_unserved_ns);
  }
  return longest;
}

}  // namespace fisherposer::server
