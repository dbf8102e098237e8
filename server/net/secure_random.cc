#include "server/net/secure_random.h"

#include <openssl/crypto.h>
#include <openssl/rand.h>

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace fisherposer::server {

void SecureRandomBytes(uint8_t* out, size_t n) {
  while (n > 0) {
    const int chunk = static_cast<int>(std::min<size_t>(n, std::numeric_limits<int>::max()));
    if (RAND_bytes(out, chunk) != 1)
      throw std::runtime_error("RAND_bytes failed: no entropy for session secrets");
    out += chunk;
    n -= static_cast<size_t>(chunk);
  }
}

bool ConstantTimeEquals(const uint8_t* a, size_t a_len, const uint8_t* b, size_t b_len) {
  return a_len == b_len && CRYPTO_memcmp(a, b, a_len) == 0;
}

}  // namespace fisherposer::server
