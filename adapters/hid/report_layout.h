// Where a 6-DoF tracker report keeps its numbers, from a YAML config, so trackers that speak
// HID work without code. Each of the three devices has a position (x, y, z) and an
// orientation quaternion (x, y, z, w); each component is a field: byte offset in the report
// (the report id, when the device uses one, is byte 0), type (i8 u8 i16 u16 i32 u32 f32,
// little endian unless `big_endian: true`) and scale (value = raw * scale; positions in
// metres, quaternions normalised after scaling). Axes are OpenXR's.
//
//   device: { vendor_id: 0x1209, product_id: 0x7f00 }
//   report: { id: 1, length: 64 }
//   head:
//     position: { offset: 1, type: i16, scale: 0.0001 }    # x, y, z consecutive
//     orientation: { offset: 7, type: i16, scale: 3.0518e-5 }  # x, y, z, w consecutive
//     tracked: { offset: 15, bit: 0 }                     # optional flag bit
//   left_hand: ...
//   right_hand: ...
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include "server/session/tracker_sample.h"

namespace fisherposer::adapters {

class LayoutError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class FieldType { kI8, kU8, kI16, kU16, kI32, kU32, kF32 };

struct VectorField {  // n consecutive components of one type
  size_t offset = 0;
  FieldType type = FieldType::kF32;
  double scale = 1.0;
};

struct DeviceLayout {
  VectorField position, orientation;
  std::optional<std::pair<size_t, int>> tracked_bit;  // byte offset, bit
};

struct ReportLayout {
  uint16_t vendor_id = 0, product_id = 0;
  int report_id = -1;  // -1: the device sends no report id
  size_t length = 0;   // expected report length (bytes)
  bool big_endian = false;
  std::array<DeviceLayout, server::kNumDevices> devices;

  static ReportLayout FromYamlText(const std::string& text, const std::string& origin = "<text>");
  static ReportLayout FromYamlFile(const std::string& path);
  // A report -> OpenXR sample (time and sequence left to the caller); nullopt when the report
  // id or length does not match.
  std::optional<server::TrackerSample> Decode(const uint8_t* report, size_t length) const;
};

size_t FieldBytes(FieldType t);

}  // namespace fisherposer::adapters
