#include "server/net/udp_datagram.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <cstring>

namespace fisherposer::server {
namespace {

std::array<uint8_t, kUdpMacBytes> Mac(const SessionSecret& secret, const char* data, size_t n) {
  std::array<uint8_t, kUdpMacBytes> out{};
  unsigned int len = 0;
  HMAC(EVP_sha256(), secret.data(), static_cast<int>(secret.size()),
       reinterpret_cast<const unsigned char*>(data), n, out.data(), &len);
  return out;
}

}  // namespace

std::string EncodeUdpDatagram(const std::string& session_id, uint64_t sequence,
                              std::string_view payload, const SessionSecret& secret) {
  std::string out(kUdpHeaderBytes, '\0');
  std::memcpy(out.data(), "FPT1", 4);
  std::memcpy(out.data() + 4, session_id.data(), std::min<size_t>(16, session_id.size()));
  for (int k = 0; k < 8; ++k) out[20 + k] = static_cast<char>((sequence >> (8 * k)) & 0xff);
  out.append(payload.data(), payload.size());
  const auto mac = Mac(secret, out.data(), out.size());
  out.append(reinterpret_cast<const char*>(mac.data()), mac.size());
  return out;
}

UdpDecodeResult DecodeUdpDatagram(
    std::string_view bytes,
    const std::function<std::optional<SessionSecret>(const std::string&)>& lookup) {
  UdpDecodeResult r;
  if (bytes.size() < kUdpHeaderBytes + kUdpMacBytes) {
    r.reason = DropReason::kUdpTooShort;
    return r;
  }
  if (bytes.size() > kUdpMaxDatagram) {
    r.reason = DropReason::kUdpTooLong;
    return r;
  }
  if (std::memcmp(bytes.data(), "FPT1", 4) != 0) {
    r.reason = DropReason::kUdpBadMagic;
    return r;
  }
  std::string id(bytes.data() + 4, 16);
  id.resize(std::strlen(id.c_str()));
  const auto secret = lookup(id);
  if (!secret) {
    r.reason = DropReason::kUdpUnknownSession;
    return r;
  }
  const size_t signed_len = bytes.size() - kUdpMacBytes;
  const auto mac = Mac(*secret, bytes.data(), signed_len);
  if (CRYPTO_memcmp(mac.data(), bytes.data() + signed_len, kUdpMacBytes) != 0) {
    r.reason = DropReason::kUdpBadMac;
    return r;
  }
  UdpDatagram d;
  d.session_id = id;
  for (int k = 0; k < 8; ++k)
    d.sequence |= static_cast<uint64_t>(static_cast<uint8_t>(bytes[20 + k])) << (8 * k);
  d.payload.assign(bytes.data() + kUdpHeaderBytes, signed_len - kUdpHeaderBytes);
  r.datagram = std::move(d);
  return r;
}

}  // namespace fisherposer::server
