#include "server/net/sha256.h"

#include <openssl/sha.h>

namespace fisherposer::server {

Sha256Digest Sha256(const uint8_t* data, size_t n) {
  Sha256Digest d{};
  SHA256(data, n, d.data());
  return d;
}

}  // namespace fisherposer::server
