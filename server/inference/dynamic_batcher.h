// Dynamic batching across sessions (after Triton's dynamic batcher): requests queue in FIFO
// order, at most one per session ("latest wins": a newer request for a queued session
// replaces the old one, which is counted as superseded); a worker takes up to max_batch
// requests, waiting at most max_queue_delay for a batch to fill; the queue is bounded and a
// full queue refuses new sessions' requests (backpressure) instead of growing.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace fisherposer::server {

struct BatcherOptions {
  size_t max_batch = 32;
  std::chrono::microseconds max_queue_delay{2000};
  size_t max_queue = 1024;
};

struct BatcherCounters {
  uint64_t submitted = 0, superseded = 0, rejected_full = 0, batches = 0, batched_requests = 0;
};

template <typename Request>
class DynamicBatcher {
 public:
  explicit DynamicBatcher(BatcherOptions options) : options_(options) {}

  enum class SubmitResult { kQueued, kReplacedOlder, kQueueFull, kClosed };

  SubmitResult Submit(const std::string& session, Request request) {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return SubmitResult::kClosed;
    ++counters_.submitted;
    for (auto& [s, r] : queue_) {
      if (s == session) {
        r = std::move(request);
        ++counters_.superseded;
        return SubmitResult::kReplacedOlder;
      }
    }
    if (queue_.size() >= options_.max_queue) {
      ++counters_.rejected_full;
      return SubmitResult::kQueueFull;
    }
    queue_.emplace_back(session, std::move(request));
    cv_.notify_one();
    return SubmitResult::kQueued;
  }

  // Blocks for the next batch (1..max_batch requests, oldest first); empty once closed and
  // drained. The lock is held only to pick the batch.
  std::vector<std::pair<std::string, Request>> NextBatch() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return closed_ || !queue_.empty(); });
    if (queue_.empty()) return {};
    const auto deadline = std::chrono::steady_clock::now() + options_.max_queue_delay;
    cv_.wait_until(lock, deadline, [&] { return closed_ || queue_.size() >= options_.max_batch; });
    std::vector<std::pair<std::string, Request>> batch;
    while (!queue_.empty() && batch.size() < options_.max_batch) {
      batch.push_back(std::move(queue_.front()));
      queue_.pop_front();
    }
    ++counters_.batches;
    counters_.batched_requests += batch.size();
    return batch;
  }

  // Wakes every waiter; queued requests are still handed out, new ones are refused.
  void Close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    cv_.notify_all();
  }

  BatcherCounters counters() const {
    std::lock_guard<std::mutex> lock(mu_);
    return counters_;
  }
  size_t queued() const {
    std::lock_guard<std::mutex> lock(mu_);
    return queue_.size();
  }

 private:
  const BatcherOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::pair<std::string, Request>> queue_;
  bool closed_ = false;
  BatcherCounters counters_;
};

}  // namespace fisherposer::server
