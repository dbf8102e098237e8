// Prometheus metrics of the daemon: counters (optionally labelled), histograms with fixed
// buckets and gauges read at scrape time, rendered in the text exposition format (version
// 0.0.4). Hot paths keep the Counter/Histogram references they get once; updates are atomic.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace fisherposer::server {

class Counter {
 public:
  void Inc(uint64_t n = 1) { value_.fetch_add(n, std::memory_order_relaxed); }
  uint64_t value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<uint64_t> value_{0};
};

class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);
  void Observe(double v);
  struct Snapshot {
    std::vector<double> bounds;
    std::vector<uint64_t> cumulative;  // per bound, then +Inf
    double sum = 0;
    uint64_t count = 0;
  };
  Snapshot Read() const;

 private:
  std::vector<double> bounds_;
  std::unique_ptr<std::atomic<uint64_t>[]> counts_;  // bounds_.size() + 1
  std::atomic<uint64_t> count_{0};
  std::atomic<double> sum_{0};
};

class MetricsRegistry {
 public:
  // labels: Prometheus label pairs without braces, e.g. `reason="bad_mac"` (may be empty).
  Counter& GetCounter(const std::string& name, const std::string& help,
                      const std::string& labels = "");
  Histogram& GetHistogram(const std::string& name, const std::string& help,
                          std::vector<double> upper_bounds);
  void AddGauge(const std::string& name, const std::string& help, std::function<double()> read);
  // Value of a counter (0 when it was never created); for tests and tools.
  uint64_t CounterValue(const std::string& name, const std::string& labels = "") const;
  std::string RenderText() const;

  // Buckets for latencies in seconds: 0.25 ms to 1 s.
  static std::vector<double> LatencyBuckets();

 private:
  struct Family {
    std::string help, type;
    std::map<std::string, std::unique_ptr<Counter>> counters;  // by labels
    std::unique_ptr<Histogram> histogram;
    std::function<double()> gauge;
  };
  Family& GetFamily(const std::string& name, const std::string& help, const std::string& type);
  mutable std::mutex mu_;
  std::map<std::string, Family> families_;
};

}  // namespace fisherposer::server
