// A bounded queue per subscriber: the publisher never blocks; when a slow subscriber's queue
// is full its oldest frame is dropped (and counted), so it can never slow the pipeline or
// other subscribers.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

namespace fisherposer::server {

template <typename Frame>
class SubscriberQueue {
 public:
  explicit SubscriberQueue(size_t capacity) : capacity_(capacity) {}

  void Push(Frame frame) {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return;
    if (queue_.size() >= capacity_) {
      queue_.pop_front();
      ++dropped_;
    }
    queue_.push_back(std::move(frame));
    cv_.notify_one();
  }

  // Next frame, waiting up to `timeout`; nullopt on timeout or once closed and drained.
  std::optional<Frame> Pop(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, timeout, [&] { return closed_ || !queue_.empty(); });
    if (queue_.empty()) return std::nullopt;
    Frame f = std::move(queue_.front());
    queue_.pop_front();
    return f;
  }

  void Close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    cv_.notify_all();
  }

  uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mu_);
    return dropped_;
  }

 private:
  const size_t capacity_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Frame> queue_;
  uint64_t dropped_ = 0;
  bool closed_ = false;
};

}  // namespace fisherposer::server
