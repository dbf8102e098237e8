// The UDP datagram decoder on arbitrary bytes: an unknown session, a known one with a fixed
// secret, and (for inputs that carry a valid MAC by construction) the payload parse.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fisherposer/v1/tracking.pb.h"
#include "server/net/udp_datagram.h"

using namespace fisherposer::server;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  SessionSecret secret{};
  secret.fill(7);
  const auto known = [&](const std::string&) -> std::optional<SessionSecret> { return secret; };
  const auto unknown = [](const std::string&) -> std::optional<SessionSecret> {
    return std::nullopt;
  };
  DecodeUdpDatagram(bytes, unknown);
  DecodeUdpDatagram(bytes, known);
  // Sign the input as a payload so that the decoder's accept path and the parse run too.
  const std::string id = size > 0 && data[0] < 128 ? "0123456789abcdef" : "";
  const auto signed_bytes = EncodeUdpDatagram(id, size, bytes, secret);
  const auto r = DecodeUdpDatagram(signed_bytes, known);
  if (r.datagram) {
    fisherposer::v1::TrackerFrame f;
    f.ParseFromString(r.datagram->payload);
  }
  return 0;
}
