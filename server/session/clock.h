// Time source of the server core, injectable so tests use simulated time instead of sleeps.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>

namespace fisherposer::server {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual uint64_t NowNs() const = 0;  // monotonic
};

class SteadyClock final : public Clock {
 public:
  uint64_t NowNs() const override {
    return static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                     std::chrono::steady_clock::now().time_since_epoch())
                                     .count());
  }
};

class ManualClock final : public Clock {
 public:
  uint64_t NowNs() const override { return now_.load(); }
  void Advance(uint64_t ns) { now_ += ns; }

 private:
  std::atomic<uint64_t> now_{1'000'000'000};
};

}  // namespace fisherposer::server
