#include "server/session/model_clock.h"

#include <cmath>
#include <limits>

namespace fisherposer::server {
namespace {
constexpr uint64_t kMaxU64 = std::numeric_limits<uint64_t>::max();
// 2^64 as a double: every double below it converts to uint64_t without overflow.
constexpr double kTwoTo64 = 18446744073709551616.0;
}  // namespace

ModelClock::ModelClock(double fps, uint64_t max_catch_up_frames)
    : fps_(fps > 0 && std::isfinite(fps) ? fps : 60.0),
      max_catch_up_(max_catch_up_frames > 0 ? max_catch_up_frames : 1) {}

uint64_t ModelClock::FrameOffset(uint64_t k) const {
  // k/fps s in ns, rounded per frame (no drift); saturates instead of wrapping.
  const double v = std::round(static_cast<double>(k) * 1e9 / fps_);
  if (!(v < kTwoTo64)) return kMaxU64;
  return static_cast<uint64_t>(v);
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
  // Everything in offsets from t0, which cannot wrap: a frame is due when its offset is at
  // most the newest sample's. The estimate uses FrameOffset's own formula (not a rounded
  // period, whose error grows with k), so it is off by double rounding only and the bounded
  // corrections below take a step at most; no input can spin them.
  const uint64_t newest_offset = newest - t0_ns_;
  const double estimate = std::floor(static_cast<double>(newest_offset) * fps_ / 1e9);
  uint64_t last_due = estimate < kTwoTo64 ? static_cast<uint64_t>(estimate) : kMaxU64;
  for (int i = 0; i < 4 && last_due < kMaxU64 && FrameOffset(last_due + 1) <= newest_offset; ++i)
    ++last_due;
  for (int i = 0; i < 4 && last_due > 0 && FrameOffset(last_due) > newest_offset; ++i) --last_due;
  if (next_frame_ > last_due) return out;
  if (last_due - next_frame_ >= max_catch_up_) {  // leap: resume near the newest sample
    const uint64_t resume = last_due - max_catch_up_ + 1;
    skipped_ += resume - next_frame_;
    next_frame_ = resume;
  }
  out.reserve(static_cast<size_t>(last_due - next_frame_ + 1));
  for (; next_frame_ <= last_due; ++next_frame_) {
    const uint64_t t = t0_ns_ + FrameOffset(next_frame_);  // <= newest: no wrap
    auto s = history.At(t);
    if (!s) {
      ++skipped_;
    } else {
      out.push_back({next_frame_, t, *s});
    }
    if (next_frame_ == kMaxU64) break;
  }
  return out;
}

}  // namespace fisherposer::server
