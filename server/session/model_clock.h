// The 60 Hz model clock of one session, on the session's own (client) clock: the first
// sample fixes t0, model frame k solves time t0 + k/60 s. Frames become due once the
// history has a sample at or after their time, so jittery 72/90/120 Hz input yields one
// model frame per 1/60 s with at most one input interval of latency.
#pragma once

#include <cstdint>
#include <vector>

#include "server/session/tracker_history.h"

namespace fisherposer::server {

struct ModelFrameInput {
  uint64_t frame_index = 0;
  uint64_t sample_time_ns = 0;
  TrackerSample trackers;  // interpolated at sample_time_ns
};

class ModelClock {
 public:
  explicit ModelClock(double fps = 60.0, uint64_t max_catch_up_frames = 30);

  // Every model frame that has become due since the last call. Frames whose time falls in a
  // tracking gap are skipped (counted in skipped()); after a leap longer than
  // max_catch_up_frames the clock jumps ahead instead of replaying the gap. Whatever the
  // sample times (any u64), one call returns at most max_catch_up_frames frames and does
  // work bounded by that, and frame times never wrap.
  std::vector<ModelFrameInput> DueFrames(const TrackerHistory& history);

  uint64_t skipped() const { return skipped_; }
  uint64_t next_frame() const { return next_frame_; }

 private:
  uint64_t FrameOffset(uint64_t k) const;  // k/fps in ns from t0, saturating at 2^64-1
  double fps_;
  uint64_t max_catch_up_;
  bool started_ = false;
  uint64_t t0_ns_ = 0, next_frame_ = 0, skipped_ = 0;
};

}  // namespace fisherposer::server
