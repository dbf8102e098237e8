// NATS subject names of the cluster. Poses: fisherposer.v1.room.<room>.<session>; directory
// heartbeats: fisherposer.v1.directory.<daemon>. Room names, session ids and daemon ids are
// client or operator text, so each becomes one subject token: [A-Za-z0-9_-]+ as is, anything
// else (dots, wildcards, spaces, non-ASCII, the empty string) as '~' + lowercase hex of its
// bytes. The two forms cannot collide ('~' is not in the plain set), and every token decodes
// back to exactly the text it came from.
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace fisherposer::server::cluster {

inline constexpr const char* kPosePrefix = "fisherposer.v1.room.";
inline constexpr const char* kDirectoryPrefix = "fisherposer.v1.directory.";

std::string EncodeToken(const std::string& text);
std::optional<std::string> DecodeToken(const std::string& token);

std::string PoseSubject(const std::string& room, const std::string& session);
std::string RoomSubjects(const std::string& room);        // every session of one room
std::string SessionSubjects(const std::string& session);  // one session, whatever its room
std::string AllPoseSubjects();                            // every room
std::string DirectorySubject(const std::string& daemon_id);
std::string AllDirectorySubjects();

struct RoomAndSession {
  std::string room, session;
};
// nullopt for anything that is not a pose subject of exactly this form.
std::optional<RoomAndSession> ParsePoseSubject(const std::string& subject);

}  // namespace fisherposer::server::cluster
