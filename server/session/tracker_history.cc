#include "server/session/tracker_history.h"

#include <algorithm>

namespace fisherposer::server {

TrackerHistory::TrackerHistory(size_t capacity, uint64_t max_gap_ns)
    : capacity_(capacity), max_gap_ns_(max_gap_ns) {}

TrackerHistory::AddResult TrackerHistory::Add(const TrackerSample& s) {
  if (!samples_.empty()) {
    if (s.sample_time_ns == samples_.back().sample_time_ns) return AddResult::kDuplicateTime;
    if (s.sample_time_ns < samples_.back().sample_time_ns) return AddResult::kOutOfOrder;
  }
  samples_.push_back(s);
  if (samples_.size() > capacity_) samples_.pop_front();
  return AddResult::kAdded;
}

std::optional<TrackerSample> TrackerHistory::At(uint64_t t) const {
  if (samples_.empty() || t < samples_.front().sample_time_ns || t > samples_.back().sample_time_ns)
    return std::nullopt;
  const auto hi =
      std::lower_bound(samples_.begin(), samples_.end(), t,
                       [](const TrackerSample& s, uint64_t v) { return s.sample_time_ns < v; });
  if (hi->sample_time_ns == t) return *hi;
  const auto lo = hi - 1;
  const uint64_t span = hi->sample_time_ns - lo->sample_time_ns;
  if (span > max_gap_ns_) return std::nullopt;
  const double a = static_cast<double>(t - lo->sample_time_ns) / static_cast<double>(span);
  TrackerSample out;
  out.sample_time_ns = t;
  out.sequence = hi->sequence;
  for (int d = 0; d < kNumDevices; ++d) {
    const auto &p0 = lo->devices[d], &p1 = hi->devices[d];
    out.devices[d].position = (1 - a) * p0.position + a * p1.position;
    out.devices[d].orientation = p0.orientation.slerp(a, p1.orientation).normalized();
    out.devices[d].tracked = p0.tracked && p1.tracked;
  }
  return out;
}

}  // namespace fisherposer::server
