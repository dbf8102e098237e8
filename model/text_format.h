// Small helpers for the project's "key = value" text formats (model config, joint maps).
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

namespace fisherposer {

// s without leading and trailing spaces, tabs and carriage returns.
inline std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

// "NAME=VALUE" with a number for VALUE (command-line settings such as --solve and
// --clip-weights) -> (NAME, VALUE). `what` names the setting in the errors.
inline std::pair<std::string, double> ParseNameNumber(const std::string& name_value,
                                                      const std::string& what) {
  const auto eq = name_value.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument("a " + what + " is NAME=VALUE, got '" + name_value + "'");
  const std::string value = name_value.substr(eq + 1);
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != value.size())
    throw std::invalid_argument(what + " '" + name_value + "': '" + value + "' is not a number");
  return {name_value.substr(0, eq), v};
}

}  // namespace fisherposer
