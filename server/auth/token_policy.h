// Who may do what, from `auth.tokens`: each entry is a bearer token, optionally scoped to
// rooms as `TOKEN@room1|room2` (the last '@' splits; room names in a scope cannot contain
// '|'). An unscoped token may act in every room; a scoped one may open sessions in, subscribe
// to and watch (viewer) only its rooms. No entries: auth is off and every caller gets every
// room. Tokens are compared in constant time. Session tokens (fp-session-token) are checked
// by the service on top of this: a bearer token never lets one client drive another's
// session.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace fisherposer::server {

// What one authenticated caller may reach.
struct RoomGrant {
  bool all_rooms = true;
  std::vector<std::string> rooms;  // when !all_rooms
  bool Allows(std::string_view room) const;
};

class TokenPolicy {
 public:
  // Throws std::invalid_argument for an entry with an empty token or an empty room list.
  explicit TokenPolicy(const std::vector<std::string>& entries);
  bool enabled() const { return !tokens_.empty(); }
  // The grant of `token`, or nullopt when it is not configured. Auth off: every room.
  std::optional<RoomGrant> Lookup(std::string_view token) const;

 private:
  struct Entry {
    std::string token;
    RoomGrant grant;
  };
  std::vector<Entry> tokens_;
};

}  // namespace fisherposer::server
