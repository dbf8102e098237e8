// Bounded polling for tests: true as soon as pred() holds, false after timeout_ms.
#pragma once

#include <chrono>
#include <thread>

namespace fisherposer::testing {

template <typename Pred>
bool WaitFor(Pred pred, int timeout_ms = 10000) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

}  // namespace fisherposer::testing
