// Client-supplied text in status messages and logs: at most 64 bytes, printable ASCII only
// (others as \xNN), so that a status cannot be used to echo a megabyte or a terminal escape.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace fisherposer::server {

inline std::string ClientText(std::string_view s, size_t max_bytes = 64) {
  std::string out;
  for (size_t i = 0; i < s.size() && i < max_bytes; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\') {
      out += static_cast<char>(c);
    } else {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (s.size() > max_bytes) out += "...(" + std::to_string(s.size()) + " bytes)";
  return out;
}

}  // namespace fisherposer::server
