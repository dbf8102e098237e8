// Unpredictable bytes for session ids, UDP/resume secrets and session tokens: OpenSSL's
// RAND_bytes (the OS entropy source behind a CSPRNG). A public session id reveals nothing
// about any secret, unlike a seeded std::mt19937_64.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "server/net/hex.h"  // ids and tokens are shown as hex

namespace fisherposer::server {

// Fills `out` with n random bytes; throws std::runtime_error when OpenSSL cannot (no entropy).
void SecureRandomBytes(uint8_t* out, size_t n);

template <size_t N>
std::array<uint8_t, N> SecureRandomArray() {
  std::array<uint8_t, N> a{};
  SecureRandomBytes(a.data(), a.size());
  return a;
}

// Constant-time equality of two byte strings of equal length (CRYPTO_memcmp); false when the
// lengths differ.
bool ConstantTimeEquals(const uint8_t* a, size_t a_len, const uint8_t* b, size_t b_len);

}  // namespace fisherposer::server
