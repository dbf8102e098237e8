// The hidapi adapter's loop: find the configured device, read its reports, decode them with
// the layout, and hand OpenXR samples (stamped with the local monotonic clock, numbered) to
// a callback; when the device disappears, keep looking for it and carry on when it is
// plugged back in (hot-plug). Runs on its own thread until Stop().
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <thread>

#include "adapters/hid/hid_device.h"
#include "adapters/hid/report_layout.h"

namespace fisherposer::adapters {

struct HidSourceStats {
  uint64_t reports = 0, decoded = 0, undecodable = 0, connects = 0, disconnects = 0;
};

class HidTrackerSource {
 public:
  using SampleFn = std::function<void(const server::TrackerSample&)>;
  HidTrackerSource(std::unique_ptr<HidBackend> backend, ReportLayout layout, SampleFn on_sample,
                   int rescan_ms = 500);
  ~HidTrackerSource();
  void Start();
  void Stop();
  HidSourceStats stats() const;
  bool connected() const { return connected_; }

 private:
  void Run();
  std::unique_ptr<HidBackend> backend_;
  ReportLayout layout_;
  SampleFn on_sample_;
  int rescan_ms_;
  std::atomic<bool> stop_{false}, connected_{false};
  std::thread thread_;
  std::atomic<uint64_t> reports_{0}, decoded_{0}, undecodable_{0}, connects_{0}, disconnects_{0};
};

}  // namespace fisherposer::adapters
