#include "adapters/hid/report_layout.h"

#include <yaml-cpp/yaml.h>

#include <cstring>

namespace fisherposer::adapters {

size_t FieldBytes(FieldType t) {
  switch (t) {
    case FieldType::kI8:
    case FieldType::kU8:
      return 1;
    case FieldType::kI16:
    case FieldType::kU16:
      return 2;
    case FieldType::kI32:
    case FieldType::kU32:
    case FieldType::kF32:
      return 4;
  }
  return 4;
}

namespace {

FieldType ParseType(const std::string& s, const std::string& where) {
  if (s == "i8") return FieldType::kI8;
  if (s == "u8") return FieldType::kU8;
  if (s == "i16") return FieldType::kI16;
  if (s == "u16") return FieldType::kU16;
  if (s == "i32") return FieldType::kI32;
  if (s == "u32") return FieldType::kU32;
  if (s == "f32") return FieldType::kF32;
  throw LayoutError(where + ": type must be one of i8 u8 i16 u16 i32 u32 f32, got '" + s + "'");
}

VectorField ParseVector(const YAML::Node& n, const std::string& where) {
  if (!n || !n.IsMap()) throw LayoutError(where + ": missing (needs offset, type, scale)");
  VectorField f;
  if (!n["offset"]) throw LayoutError(where + ".offset: missing");
  f.offset = n["offset"].as<size_t>();
  // HID reports are at most 64 KiB; a larger offset would overflow the bound computed from it.
  if (f.offset > 65535) throw LayoutError(where + ".offset: beyond a HID report (65535)");
  f.type = ParseType(n["type"] ? n["type"].as<std::string>() : "f32", where + ".type");
  f.scale = n["scale"] ? n["scale"].as<double>() : 1.0;
  return f;
}

double ReadField(const uint8_t* p, FieldType t, bool big_endian) {
  const size_t n = FieldBytes(t);
  uint8_t b[4] = {0, 0, 0, 0};
  for (size_t i = 0; i < n; ++i) b[i] = big_endian ? p[n - 1 - i] : p[i];
  uint32_t u = 0;
  for (size_t i = 0; i < n; ++i) u |= static_cast<uint32_t>(b[i]) << (8 * i);
  switch (t) {
    case FieldType::kI8:
      return static_cast<int8_t>(u);
    case FieldType::kU8:
      return u;
    case FieldType::kI16:
      return static_cast<int16_t>(u);
    case FieldType::kU16:
      return u;
    case FieldType::kI32:
      return static_cast<int32_t>(u);
    case FieldType::kU32:
      return u;
    case FieldType::kF32: {
      float f;
      std::memcpy(&f, &u, 4);
      return f;
    }
  }
  return 0;
}

ReportLayout Parse(const YAML::Node& root, const std::string& origin) {
  ReportLayout l;
  if (!root.IsMap()) throw LayoutError(origin + ": expected a mapping");
  if (const auto d = root["device"]) {
    l.vendor_id = d["vendor_id"] ? d["vendor_id"].as<uint16_t>() : 0;
    l.product_id = d["product_id"] ? d["product_id"].as<uint16_t>() : 0;
  }
  if (const auto r = root["report"]) {
    l.report_id = r["id"] ? r["id"].as<int>() : -1;
    l.length = r["length"] ? r["length"].as<size_t>() : 0;
    l.big_endian = r["big_endian"] ? r["big_endian"].as<bool>() : false;
  }
  const char* names[] = {"head", "left_hand", "right_hand"};
  size_t needed = 0;
  for (int k = 0; k < server::kNumDevices; ++k) {
    const std::string where = origin + ": " + names[k];
    const auto n = root[names[k]];
    if (!n) throw LayoutError(where + ": missing");
    auto& d = l.devices[k];
    d.position = ParseVector(n["position"], where + ".position");
    d.orientation = ParseVector(n["orientation"], where + ".orientation");
    needed = std::max({needed, d.position.offset + 3 * FieldBytes(d.position.type),
                       d.orientation.offset + 4 * FieldBytes(d.orientation.type)});
    if (const auto t = n["tracked"]) {
      d.tracked_bit = std::make_pair(t["offset"].as<size_t>(), t["bit"] ? t["bit"].as<int>() : 0);
      if (d.tracked_bit->first > 65535 || d.tracked_bit->second < 0 || d.tracked_bit->second > 7)
        throw LayoutError(where + ".tracked: offset beyond 65535 or bit outside 0..7");
      needed = std::max(needed, d.tracked_bit->first + 1);
    }
  }
  if (l.length == 0) l.length = needed;
  if (needed > l.length)
    throw LayoutError(origin + ": fields reach byte " + std::to_string(needed) +
                      " beyond report.length " + std::to_string(l.length));
  return l;
}

}  // namespace

ReportLayout ReportLayout::FromYamlText(const std::string& text, const std::string& origin) {
  try {
    return Parse(YAML::Load(text), origin);
  } catch (const YAML::Exception& e) {
    throw LayoutError(origin + ": " + e.what());
  }
}

ReportLayout ReportLayout::FromYamlFile(const std::string& path) {
  try {
    return Parse(YAML::LoadFile(path), path);
  } catch (const YAML::BadFile&) {
    throw LayoutError(path + ": cannot read the layout file");
  } catch (const YAML::Exception& e) {
    throw LayoutError(path + ": " + e.what());
  }
}

std::optional<server::TrackerSample> ReportLayout::Decode(const uint8_t* report, size_t n) const {
  if (n < length) return std::nullopt;
  if (report_id >= 0 && report[0] != report_id) return std::nullopt;
  server::TrackerSample s;
  for (int k = 0; k < server::kNumDevices; ++k) {
    const auto& d = devices[k];
    auto& out = s.devices[k];
    const size_t pb = FieldBytes(d.position.type), qb = FieldBytes(d.orientation.type);
    for (int a = 0; a < 3; ++a)
      out.position[a] =
          ReadField(report + d.position.offset + a * pb, d.position.type, big_endian) *
          d.position.scale;
    double q[4];
    for (int a = 0; a < 4; ++a)
      q[a] = ReadField(report + d.orientation.offset + a * qb, d.orientation.type, big_endian) *
             d.orientation.scale;
    out.orientation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]);
    const double norm = out.orientation.norm();
    if (norm > 1e-6)
      out.orientation.coeffs() /= norm;  // fixed-point quaternions are only nearly unit
    out.tracked = !d.tracked_bit || (report[d.tracked_bit->first] >> d.tracked_bit->second) & 1;
  }
  return s;
}

}  // namespace fisherposer::adapters
