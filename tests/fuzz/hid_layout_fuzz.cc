// The HID report layout: YAML text up to the first NUL, then report bytes decoded with it
// (always also with a fixed valid layout, so the decoder is fuzzed even when the YAML is not
// a layout). LayoutError is the only way out.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>

#include "adapters/hid/report_layout.h"

using fisherposer::adapters::LayoutError;
using fisherposer::adapters::ReportLayout;

namespace {
const char* kValid = R"(
device: { vendor_id: 0x1209, product_id: 0x7f00 }
report: { id: 3, length: 48 }
head:
  position: { offset: 1, type: i16, scale: 0.001 }
  orientation: { offset: 7, type: i16, scale: 3.0517578125e-05 }
  tracked: { offset: 47, bit: 0 }
left_hand:
  position: { offset: 15, type: i16, scale: 0.001 }
  orientation: { offset: 21, type: i16, scale: 3.0517578125e-05 }
  tracked: { offset: 47, bit: 1 }
right_hand:
  position: { offset: 29, type: f32 }
  orientation: { offset: 41, type: i8, scale: 0.0078125 }
)";
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const auto valid = [] {
    try {
      return std::optional<ReportLayout>(ReportLayout::FromYamlText(kValid));
    } catch (const LayoutError&) {
      return std::optional<ReportLayout>();
    }
  }();
  const char* begin = reinterpret_cast<const char*>(data);
  const char* split = static_cast<const char*>(std::memchr(begin, 0, size));
  const std::string yaml(begin, split ? split : begin + size);
  const uint8_t* report = split ? data + (split - begin) + 1 : data;
  const size_t report_len = split ? size - static_cast<size_t>(split - begin) - 1 : size;
  if (valid) valid->Decode(report, report_len);
  try {
    const auto layout = ReportLayout::FromYamlText(yaml, "<fuzz>");
    layout.Decode(report, report_len);
  } catch (const LayoutError&) {
  }
  return 0;
}
