#include "server/session/model_clock.h"

#include <cmath>

namespace fisherposer::server {

ModelClock::ModelClock(double fps, uint64_t max_catch_up_frames)
    : fps_(fps),
      period_ns_(static_cast<uint64_t>(std::llround(1e9 / fps))),
      max_catch_up_(max_catch_up_frames) {}

uint64_t ModelClock::FrameTime(uint64_t k) const {
  return t0_ns_ + static_cast<uint64_t>(std::llround(static_cast<double>(k) * 1e9 / fps_));
}

std::vector<ModelFrameInput> ModelClock::DueFrames(const TrackerHistory& history) {
  std::vector<ModelFrameInput> out;
  if (history.empty()) return out;
  if (!started_) {
    started_ = true;
    t0_ns_ = history.oldest_ns();
    next_frame_ = 0;
  }
  const uint64_t newest = history.newest_ns();
  if (newest < t0_ns_) return out;
  uint64_t last_due = (newest - t0_ns_) / period_ns_;
  while (FrameTime(last_due + 1) <= newest) ++last_due;  // period_ns_ is rounded
  while (last_due > 0 && FrameTime(last_due) > newest) --last_due;
  if (last_due + 1 > next_frame_ + max_catch_up_) {  // leap: resume near the newest sample
    skipped_ += last_due + 1 - max_catch_up_ - next_frame_;
    next_frame_ = last_due + 1 - max_catch_up_;
  }
  for (; next_frame_ <= last_due; ++next_frame_) {
    const uint64_t t = FrameTime(next_frame_);
    auto s = history.At(t);
    if (!s) {
      ++skipped_;
      continue;
    }
    out.push_back({next_frame_, t, *s});
  }
  return out;
}

}  // namespace fisherposer::server
