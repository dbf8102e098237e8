#include "server/auth/token_policy.h"

#include <openssl/crypto.h>

#include <algorithm>
#include <stdexcept>

namespace fisherposer::server {

bool RoomGrant::Allows(std::string_view room) const {
  return all_rooms || std::find(rooms.begin(), rooms.end(), room) != rooms.end();
}

TokenPolicy::TokenPolicy(const std::vector<std::string>& entries) {
  for (const auto& e : entries) {
    Entry entry;
    const auto at = e.rfind('@');
    entry.token = e.substr(0, at);
    if (at != std::string::npos) {
      entry.grant.all_rooms = false;
      const std::string list = e.substr(at + 1);
      size_t start = 0;
      while (start <= list.size()) {
        const auto bar = list.find('|', start);
        const std::string room =
            list.substr(start, bar == std::string::npos ? std::string::npos : bar - start);
        if (!room.empty()) entry.grant.rooms.push_back(room);
        if (bar == std::string::npos) break;
        start = bar + 1;
      }
      if (entry.grant.rooms.empty())
        throw std::invalid_argument("auth.tokens: an entry ends in '@' without rooms");
    }
    if (entry.token.empty()) throw std::invalid_argument("auth.tokens: an entry has no token");
    tokens_.push_back(std::move(entry));
  }
}

std::optional<RoomGrant> TokenPolicy::Lookup(std::string_view token) const {
  if (tokens_.empty()) return RoomGrant{};
  const Entry* found = nullptr;
  for (const auto& e : tokens_) {  // every entry is compared, in constant time each
    const bool eq = e.token.size() == token.size() &&
                    CRYPTO_memcmp(e.token.data(), token.data(), token.size()) == 0;
    if (eq && !found) found = &e;
  }
  if (!found) return std::nullopt;
  return found->grant;
}

}  // namespace fisherposer::server
