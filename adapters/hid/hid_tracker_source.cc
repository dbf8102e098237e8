#include "adapters/hid/hid_tracker_source.h"

#include <chrono>
#include <vector>

#include "server/session/clock.h"

namespace fisherposer::adapters {

HidTrackerSource::HidTrackerSource(std::unique_ptr<HidBackend> backend, ReportLayout layout,
                                   SampleFn on_sample, int rescan_ms)
    : backend_(std::move(backend)),
      layout_(std::move(layout)),
      on_sample_(std::move(on_sample)),
      rescan_ms_(rescan_ms) {}

HidTrackerSource::~HidTrackerSource() { Stop(); }

void HidTrackerSource::Start() {
  thread_ = std::thread([this] { Run(); });
}

void HidTrackerSource::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

HidSourceStats HidTrackerSource::stats() const {
  return {reports_.load(), decoded_.load(), undecodable_.load(), connects_.load(),
          disconnects_.load()};
}

void HidTrackerSource::Run() {
  std::vector<uint8_t> buf(std::max<size_t>(layout_.length, 64) + 1);
  uint64_t sequence = 0;
  while (!stop_) {
    std::unique_ptr<HidDevice> device;
    for (const auto& info : backend_->Enumerate(layout_.vendor_id, layout_.product_id)) {
      if ((device = backend_->Open(info.path))) break;
    }
    if (!device) {
      std::this_thread::sleep_for(std::chrono::milliseconds(rescan_ms_));
      continue;
    }
    ++connects_;
    connected_ = true;
    while (!stop_) {
      const int n = device->Read(buf.data(), buf.size(), 50);
      if (n < 0) {  // unplugged
        ++disconnects_;
        break;
      }
      if (n == 0) continue;
      ++reports_;
      auto sample = layout_.Decode(buf.data(), static_cast<size_t>(n));
      if (!sample) {
        ++undecodable_;
        continue;
      }
      sample->sequence = ++sequence;
      sample->sample_time_ns = server::SteadyClock().NowNs();
      ++decoded_;
      on_sample_(*sample);
    }
    connected_ = false;
  }
}

}  // namespace fisherposer::adapters
