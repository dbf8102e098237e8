// The UDP datagram of the tracker path: a fixed header, the serialized TrackerFrame and an
// HMAC-SHA256 under the session's secret (OpenSSL).
//
//   offset  size  field
//   0       4     magic "FPT1"
//   4       16    session id (ASCII, zero-padded)
//   20      8     sequence number, little endian
//   28      n     payload (a serialized fisherposer.v1.TrackerFrame)
//   28+n    32    HMAC-SHA256(secret, bytes [0, 28+n))
//
// The MAC is checked (in constant time) before anything else in the datagram is trusted;
// replay protection (AntiReplayWindow) runs after it.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>

#include "server/metrics/drop_reason.h"

namespace fisherposer::server {

inline constexpr size_t kUdpHeaderBytes = 28, kUdpMacBytes = 32, kUdpMaxDatagram = 1400;

using SessionSecret = std::array<uint8_t, 32>;

std::string EncodeUdpDatagram(const std::string& session_id, uint64_t sequence,
                              std::string_view payload, const SessionSecret& secret);

struct UdpDatagram {
  std::string session_id;
  uint64_t sequence = 0;
  std::string payload;
};

// lookup: the secret of a session id, or nullopt for unknown sessions.
struct UdpDecodeResult {
  std::optional<UdpDatagram> datagram;
  // When !datagram: kUdpTooShort, kUdpTooLong, kUdpBadMagic, kUdpUnknownSession or kUdpBadMac.
  DropReason reason = DropReason::kUdpTooShort;
};
UdpDecodeResult DecodeUdpDatagram(
    std::string_view bytes,
    const std::function<std::optional<SessionSecret>(const std::string&)>& lookup);

}  // namespace fisherposer::server
