// Per-session token bucket on ingress: `rate_hz` samples per second sustained, `burst` at once.
// A client sending faster than any headset (or a flood) is throttled without touching other
// sessions. Not thread-safe: used under the session's lock.
#pragma once

#include <algorithm>
#include <cstdint>

namespace fisherposer::server {

class RateLimiter {
 public:
  RateLimiter(double rate_hz, double burst) : rate_hz_(rate_hz), burst_(burst), tokens_(burst) {}

  // True when a sample arriving at now_ns (server clock) may pass.
  bool Allow(uint64_t now_ns) {
    if (rate_hz_ <= 0) return true;  // unlimited
    if (last_ns_ != 0 && now_ns > last_ns_)
      tokens_ =
          std::min(burst_, tokens_ + static_cast<double>(now_ns - last_ns_) * 1e-9 * rate_hz_);
    last_ns_ = now_ns;
    if (tokens_ < 1.0) return false;
    tokens_ -= 1.0;
    return true;
  }

 private:
  double rate_hz_, burst_, tokens_;
  uint64_t last_ns_ = 0;
};

}  // namespace fisherposer::server
