// Which threads are stuck: each unit of work (one datagram, one ingest call, one batch, one
// reaper pass) runs inside a StallMonitor::Busy scope that stamps when it began. A thread is
// stuck when one unit has been running longer than the limit; idle threads (waiting for work)
// are never stuck. /healthz and the gRPC health service report NOT_SERVING while any is, and
// the daemon's watchdog logs which (cf. Envoy's watchdog and overload manager).
//
// Slots are per (name, thread): a name used from many threads (gRPC's ingest callbacks) gets
// one slot per thread, so concurrent calls never hide each other.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/session/clock.h"

namespace fisherposer::server {

class StallMonitor {
 public:
  explicit StallMonitor(const Clock& clock);

  struct Slot {
    std::string name;
    std::thread::id thread;
    std::atomic<uint64_t> busy_since_ns{0};  // 0: idle
    std::atomic<uint64_t> units{0};          // units of work finished (a heartbeat count)
  };

  // Marks the calling thread busy on `name` for the scope's lifetime. Nestable: only the
  // outermost scope per slot stamps.
  class Busy {
   public:
    Busy(StallMonitor* monitor, const char* name);
    ~Busy();
    Busy(const Busy&) = delete;
    Busy& operator=(const Busy&) = delete;

   private:
    Slot* slot_ = nullptr;
    const Clock* clock_ = nullptr;
    bool outer_ = false;
  };

  struct Stall {
    std::string name;
    double busy_s;
  };
  // Slots busy for longer than limit_ns, now.
  std::vector<Stall> Stuck(uint64_t limit_ns) const;
  // Units of work finished by every slot of `name` (for tests and metrics).
  uint64_t Units(const std::string& name) const;

 private:
  Slot* SlotFor(const char* name);
  const Clock& clock_;
  const uint64_t id_;  // unique per monitor, so a thread's slot cache never outlives one
  mutable std::mutex mu_;
  std::deque<Slot> slots_;  // stable addresses
};

}  // namespace fisherposer::server
