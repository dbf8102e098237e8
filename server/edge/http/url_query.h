// A request target split into its path and decoded query parameters
// ("/viewer/ws?room=my%20room&token=x" -> "/viewer/ws", {room: "my room", token: "x"}).
#pragma once

#include <map>
#include <string>
#include <string_view>

namespace fisherposer::server {

struct RequestTarget {
  std::string path;  // not decoded: static file lookup refuses '%' outright
  std::map<std::string, std::string> query;
  std::string Param(const std::string& key) const {
    const auto it = query.find(key);
    return it == query.end() ? std::string() : it->second;
  }
};

RequestTarget ParseRequestTarget(std::string_view target);
// Percent-decoding with '+' as space; malformed escapes are kept as they are.
std::string DecodeQueryComponent(std::string_view text);

}  // namespace fisherposer::server
