// Small helpers for the project's "key = value" text formats (model config, joint maps).
#pragma once

#include <string>

namespace fisherposer {

// s without leading and trailing spaces, tabs and carriage returns.
inline std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

}  // namespace fisherposer
