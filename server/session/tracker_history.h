// Timestamped tracker samples of one session with interpolated queries (positions lerp,
// orientations slerp) — the ring buffer the 60 Hz resampler reads (cf. Monado's relation
// history).
#pragma once

#include <deque>
#include <optional>

#include "server/session/tracker_sample.h"

namespace fisherposer::server {

class TrackerHistory {
 public:
  explicit TrackerHistory(size_t capacity = 512, uint64_t max_gap_ns = 250'000'000);

  enum class AddResult { kAdded, kOutOfOrder, kDuplicateTime };
  // Samples must arrive in increasing sample time; others are refused (and counted by the
  // caller) so a late packet never rewrites history.
  AddResult Add(const TrackerSample& sample);

  // The pose at time t: interpolated between the samples around it, or nullopt when t is
  // outside the history or falls in a gap longer than max_gap_ns (tracking lost).
  std::optional<TrackerSample> At(uint64_t t_ns) const;

  bool empty() const { return samples_.empty(); }
  uint64_t oldest_ns() const { return samples_.front().sample_time_ns; }
  uint64_t newest_ns() const { return samples_.back().sample_time_ns; }
  size_t size() const { return samples_.size(); }

 private:
  size_t capacity_;
  uint64_t max_gap_ns_;
  std::deque<TrackerSample> samples_;
};

}  // namespace fisherposer::server
