// SHA-256 (OpenSSL): how a cluster directory names a session token without revealing it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace fisherposer::server {

using Sha256Digest = std::array<uint8_t, 32>;

Sha256Digest Sha256(const uint8_t* data, size_t n);

}  // namespace fisherposer::server
