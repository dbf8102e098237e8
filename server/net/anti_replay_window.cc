#include "server/net/anti_replay_window.h"

namespace fisherposer::server {

AntiReplayWindow::Verdict AntiReplayWindow::CheckAndUpdate(uint64_t seq) {
  if (any_ && seq < highest_ && highest_ - seq >= kSize) {
    too_old_run_ = too_old_run_ > 0 && seq > too_old_last_ ? too_old_run_ + 1 : 1;
    too_old_last_ = seq;
    if (too_old_run_ < kRestartAfter) return Verdict::kTooOld;
    any_ = false;  // the sender restarted: this number begins the new window
  }
  too_old_run_ = 0;
  if (!any_) {
    any_ = true;
    highest_ = seq;
    seen_.reset();
    seen_.set(0);
    return Verdict::kAccept;
  }
  if (seq > highest_) {
    const uint64_t shift = seq - highest_;
    seen_ = shift >= kSize ? std::bitset<kSize>() : (seen_ << shift);
    seen_.set(0);
    highest_ = seq;
    return Verdict::kAccept;
  }
  const uint64_t age = highest_ - seq;
  if (seen_.test(age)) return Verdict::kReplay;
  seen_.set(age);
  return Verdict::kAccept;
}

}  // namespace fisherposer::server
