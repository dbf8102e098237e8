// Sliding anti-replay window over 64-bit sequence numbers (RFC 4303 §3.4.3): accepts each
// number at most once and nothing older than the window. A sender that restarted (its
// numbers begin again from 1) is recognised as the gRPC path recognises a restarted clock:
// after kRestartAfter consecutive too-old numbers, each higher than the one before, the
// window starts afresh at the last of them. The cost: someone replaying that many captured
// datagrams of a session in order gets them accepted once more (they are authenticated, so
// nothing new can be injected; the sample-time checks still apply).
#pragma once

#include <bitset>
#include <cstdint>

namespace fisherposer::server {

class AntiReplayWindow {
 public:
  static constexpr uint64_t kSize = 256;
  static constexpr int kRestartAfter = 30;
  enum class Verdict { kAccept, kReplay, kTooOld };

  // Checks and, when accepted, records `sequence`. Call only after the message is
  // authenticated, so forged numbers cannot advance the window.
  Verdict CheckAndUpdate(uint64_t sequence);
  uint64_t highest() const { return highest_; }

 private:
  bool any_ = false;
  uint64_t highest_ = 0;
  std::bitset<kSize> seen_;  // bit i: highest_ - i was seen
  int too_old_run_ = 0;      // consecutive too-old numbers, increasing
  uint64_t too_old_last_ = 0;
};

}  // namespace fisherposer::server
