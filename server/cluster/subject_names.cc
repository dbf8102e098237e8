#include "server/cluster/subject_names.h"

#include <cstring>

namespace fisherposer::server::cluster {
namespace {

bool Plain(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-';
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;  // only lowercase is ever written: one text, one token
}

}  // namespace

std::string EncodeToken(const std::string& text) {
  bool plain = !text.empty();
  for (char c : text) plain = plain && Plain(c);
  if (plain) return text;
  static const char* digits = "0123456789abcdef";
  std::string out = "~";
  for (unsigned char c : text) {
    out.push_back(digits[c >> 4]);
    out.push_back(digits[c & 15]);
  }
  return out;
}

std::optional<std::string> DecodeToken(const std::string& token) {
  if (token.empty()) return std::nullopt;
  if (token[0] != '~') {
    for (char c : token)
      if (!Plain(c)) return std::nullopt;
    return token;
  }
  if (token.size() % 2 != 1) return std::nullopt;
  std::string out;
  for (size_t i = 1; i < token.size(); i += 2) {
    const int hi = HexValue(token[i]), lo = HexValue(token[i + 1]);
    if (hi < 0 || lo < 0) return std::nullopt;
    out.push_back(static_cast<char>(hi * 16 + lo));
  }
  // The plain form is the only encoding of plain text: "~61" for "a" is refused.
  if (EncodeToken(out) != token) return std::nullopt;
  return out;
}

std::string PoseSubject(const std::string& room, const std::string& session) {
  return kPosePrefix + EncodeToken(room) + "." + EncodeToken(session);
}
std::string RoomSubjects(const std::string& room) { return kPosePrefix + EncodeToken(room) + ".*"; }
std::string SessionSubjects(const std::string& session) {
  return std::string(kPosePrefix) + "*." + EncodeToken(session);
}
std::string AllPoseSubjects() { return std::string(kPosePrefix) + ">"; }
std::string DirectorySubject(const std::string& daemon_id) {
  return kDirectoryPrefix + EncodeToken(daemon_id);
}
std::string AllDirectorySubjects() { return std::string(kDirectoryPrefix) + "*"; }

std::optional<RoomAndSession> ParsePoseSubject(const std::string& subject) {
  const size_t n = std::strlen(kPosePrefix);
  if (subject.compare(0, n, kPosePrefix) != 0) return std::nullopt;
  const std::string rest = subject.substr(n);
  const size_t dot = rest.find('.');
  if (dot == std::string::npos || rest.find('.', dot + 1) != std::string::npos) return std::nullopt;
  auto room = DecodeToken(rest.substr(0, dot));
  auto session = DecodeToken(rest.substr(dot + 1));
  if (!room || !session) return std::nullopt;
  return RoomAndSession{*room, *session};
}

}  // namespace fisherposer::server::cluster
