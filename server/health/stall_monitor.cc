#include "server/health/stall_monitor.h"

#include <algorithm>

namespace fisherposer::server {

namespace {
std::atomic<uint64_t> next_monitor_id{1};
}

StallMonitor::StallMonitor(const Clock& clock) : clock_(clock), id_(next_monitor_id++) {}

StallMonitor::Slot* StallMonitor::SlotFor(const char* name) {
  // Per-thread cache of this thread's slots (a thread uses few names).
  thread_local std::vector<std::pair<uint64_t, Slot*>> cache;
  for (const auto& [m, s] : cache)
    if (m == id_ && s->name == name) return s;
  std::lock_guard<std::mutex> lock(mu_);
  Slot& s = slots_.emplace_back();
  s.name = name;
  s.thread = std::this_thread::get_id();
  cache.emplace_back(id_, &s);
  return &s;
}

StallMonitor::Busy::Busy(StallMonitor* monitor, const char* name) {
  if (!monitor) return;
  slot_ = monitor->SlotFor(name);
  clock_ = &monitor->clock_;
  uint64_t idle = 0;
  // A clock reading of 0 would read as idle; 1 ns later is the same instant for a watchdog.
  const uint64_t now = std::max<uint64_t>(1, clock_->NowNs());
  outer_ = slot_->busy_since_ns.compare_exchange_strong(idle, now);
}

StallMonitor::Busy::~Busy() {
  if (!slot_ || !outer_) return;
  slot_->busy_since_ns.store(0);
  slot_->units.fetch_add(1, std::memory_order_relaxed);
}

std::vector<StallMonitor::Stall> StallMonitor::Stuck(uint64_t limit_ns) const {
  const uint64_t now = clock_.NowNs();
  std::vector<Stall> out;
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& s : slots_) {
    const uint64_t since = s.busy_since_ns.load();
    if (since != 0 && now > since && now - since > limit_ns)
      out.push_back({s.name, (now - since) * 1e-9});
  }
  return out;
}

uint64_t StallMonitor::Units(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mu_);
  uint64_t n = 0;
  for (const auto& s : slots_)
    if (s.name == name) n += s.units.load();
  return n;
}

}  // namespace fisherposer::server
