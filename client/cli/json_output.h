// JSON output of the command-line program (eval --json, subscribe --json, sessions --json):
// built with nlohmann::json, keys in the order they are set.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

namespace fisherposer::cli {

using Json = nlohmann::ordered_json;

// One line (indent < 0) or indented; invalid UTF-8 in a string becomes U+FFFD instead of
// throwing (names come from files and clients); NaN and infinities become null.
inline std::string DumpJson(const Json& j, int indent = -1) {
  return j.dump(indent, ' ', false, Json::error_handler_t::replace);
}

// v to `digits` decimals: a float's 1.62 prints as 1.62, not as 1.6200000047683716.
inline double Rounded(double v, int digits) {
  const double scale = std::pow(10.0, digits);
  return std::isfinite(v) ? std::round(v * scale) / scale : v;
}

}  // namespace fisherposer::cli
