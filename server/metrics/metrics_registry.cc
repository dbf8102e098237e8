#include "server/metrics/metrics_registry.h"

#include <sstream>
#include <stdexcept>

namespace fisherposer::server {

Histogram::Histogram(std::vector<double> upper_bounds)
    : bounds_(std::move(upper_bounds)), counts_(new std::atomic<uint64_t>[bounds_.size() + 1]) {
  for (size_t i = 0; i <= bounds_.size(); ++i) counts_[i] = 0;
}

void Histogram::Observe(double v) {
  size_t i = 0;
  while (i < bounds_.size() && v > bounds_[i]) ++i;
  counts_[i].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  double s = sum_.load(std::memory_order_relaxed);
  while (!sum_.compare_exchange_weak(s, s + v, std::memory_order_relaxed)) {
  }
}

Histogram::Snapshot Histogram::Read() const {
  Snapshot s;
  s.bounds = bounds_;
  uint64_t acc = 0;
  for (size_t i = 0; i <= bounds_.size(); ++i) {
    acc += counts_[i].load(std::memory_order_relaxed);
    s.cumulative.push_back(acc);
  }
  s.count = acc;
  s.sum = sum_.load(std::memory_order_relaxed);
  return s;
}

MetricsRegistry::Family& MetricsRegistry::GetFamily(const std::string& name,
                                                    const std::string& help,
                                                    const std::string& type) {
  auto& f = families_[name];
  if (f.type.empty()) {
    f.type = type;
    f.help = help;
  } else if (f.type != type) {
    throw std::logic_error("metric " + name + " registered as " + f.type + " and " + type);
  }
  return f;
}

Counter& MetricsRegistry::GetCounter(const std::string& name, const std::string& help,
                                     const std::string& labels) {
  std::lock_guard<std::mutex> lock(mu_);
  auto& slot = GetFamily(name, help, "counter").counters[labels];
  if (!slot) slot = std::make_unique<Counter>();
  return *slot;
}

Histogram& MetricsRegistry::GetHistogram(const std::string& name, const std::string& help,
                                         std::vector<double> upper_bounds) {
  std::lock_guard<std::mutex> lock(mu_);
  auto& f = GetFamily(name, help, "histogram");
  if (!f.histogram) f.histogram = std::make_unique<Histogram>(std::move(upper_bounds));
  return *f.histogram;
}

void MetricsRegistry::AddGauge(const std::string& name, const std::string& help,
                               std::function<double()> read) {
  std::lock_guard<std::mutex> lock(mu_);
  GetFamily(name, help, "gauge").gauge = std::move(read);
}

uint64_t MetricsRegistry::CounterValue(const std::string& name, const std::string& labels) const {
  std::lock_guard<std::mutex> lock(mu_);
  const auto f = families_.find(name);
  if (f == families_.end()) return 0;
  const auto c = f->second.counters.find(labels);
  return c == f->second.counters.end() ? 0 : c->second->value();
}

std::vector<double> MetricsRegistry::LatencyBuckets() {
  return {0.00025, 0.0005, 0.001, 0.002, 0.004, 0.008, 0.012,
          0.016,   0.020,  0.033, 0.050, 0.1,   0.25,  1.0};
}

std::string MetricsRegistry::RenderText() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::ostringstream out;
  for (const auto& [name, f] : families_) {
    out << "# HELP " << name << ' ' << f.help << "\n# TYPE " << name << ' ' << f.type << '\n';
    if (f.type == "counter") {
      for (const auto& [labels, c] : f.counters)
        out << name << (labels.empty() ? "" : "{" + labels + "}") << ' ' << c->value() << '\n';
    } else if (f.type == "gauge") {
      out << name << ' ' << (f.gauge ? f.gauge() : 0.0) << '\n';
    } else if (f.histogram) {
      const auto s = f.histogram->Read();
      for (size_t i = 0; i < s.bounds.size(); ++i)
        out << name << "_bucket{le=\"" << s.bounds[i] << "\"} " << s.cumulative[i] << '\n';
      out << name << "_bucket{le=\"+Inf\"} " << s.count << '\n'
          << name << "_sum " << s.sum << '\n'
          << name << "_count " << s.count << '\n';
    }
  }
  return out.str();
}

}  // namespace fisherposer::server
