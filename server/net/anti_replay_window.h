// Sliding anti-replay window over 64-bit sequence numbers (RFC 4303 §3.4.3): accepts each
// number at most once and nothing older than the window.
#pragma once

#include <bitset>
#include <cstdint>

namespace fisherposer::server {

class AntiReplayWindow {
 public:
  static constexpr uint64_t kSize = 256;
  enum class Verdict { kAccept, kReplay, kTooOld };

  // Checks and, when accepted, records `sequence`. Call only after the message is
  // authenticated, so forged numbers cannot advance the window.
  Verdict CheckAndUpdate(uint64_t sequence);
  uint64_t highest() const { return highest_; }

 private:
  bool any_ = false;
  uint64_t highest_ = 0;
  std::bitset<kSize> seen_;  // bit i: highest_ - i was seen
};

}  // namespace fisherposer::server
