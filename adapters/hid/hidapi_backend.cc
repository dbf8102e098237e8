#include <hidapi/hidapi.h>

#include <stdexcept>

#include "adapters/hid/hid_device.h"

namespace fisherposer::adapters {
namespace {

std::string Narrow(const wchar_t* w) {
  std::string s;
  for (; w && *w; ++w) s += static_cast<char>(*w < 128 ? *w : '?');
  return s;
}

class HidapiDevice final : public HidDevice {
 public:
  explicit HidapiDevice(hid_device* d) : d_(d) {}
  ~HidapiDevice() override { hid_close(d_); }
  int Read(uint8_t* buf, size_t capacity, int timeout_ms) override {
    return hid_read_timeout(d_, buf, capacity, timeout_ms);  // -1 on error (unplugged)
  }

 private:
  hid_device* d_;
};

class HidapiBackend final : public HidBackend {
 public:
  HidapiBackend() {
    if (hid_init() != 0) throw std::runtime_error("hidapi: hid_init failed");
  }
  ~HidapiBackend() override { hid_exit(); }
  std::vector<HidDeviceInfo> Enumerate(uint16_t vid, uint16_t pid) override {
    std::vector<HidDeviceInfo> out;
    hid_device_info* list = hid_enumerate(vid, pid);
    for (auto* d = list; d; d = d->next)
      out.push_back({d->path, d->vendor_id, d->product_id, Narrow(d->serial_number)});
    hid_free_enumeration(list);
    return out;
  }
  std::unique_ptr<HidDevice> Open(const std::string& path) override {
    hid_device* d = hid_open_path(path.c_str());
    if (!d) return nullptr;
    return std::make_unique<HidapiDevice>(d);
  }
};

}  // namespace

std::unique_ptr<HidBackend> MakeHidapiBackend() { return std::make_unique<HidapiBackend>(); }

}  // namespace fisherposer::adapters
