// The small HID-device interface the hidapi adapter is written against, so tests replay
// recorded reports without hardware (cf. Monado's split of drivers from the OS layer).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace fisherposer::adapters {

struct HidDeviceInfo {
  std::string path;
  uint16_t vendor_id = 0, product_id = 0;
  std::string serial;
};

class HidDevice {
 public:
  virtual ~HidDevice() = default;
  // One input report into `buf`: its length, 0 on timeout, -1 once the device is gone.
  virtual int Read(uint8_t* buf, size_t capacity, int timeout_ms) = 0;
};

class HidBackend {
 public:
  virtual ~HidBackend() = default;
  // Attached devices matching vendor/product (0 = any).
  virtual std::vector<HidDeviceInfo> Enumerate(uint16_t vendor_id, uint16_t product_id) = 0;
  virtual std::unique_ptr<HidDevice> Open(const std::string& path) = 0;  // nullptr on failure
};

// The real backend (hidapi, hidraw on Linux).
std::unique_ptr<HidBackend> MakeHidapiBackend();

}  // namespace fisherposer::adapters
