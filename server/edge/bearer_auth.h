// Bearer-token check on gRPC calls: `authorization: Bearer <token>` metadata against the
// tokens of the config (compared in constant time). No tokens configured = auth off. The
// HTTP side uses Accepts for the web viewer's ?token=.
#pragma once

#include <grpcpp/grpcpp.h>
#include <openssl/crypto.h>

#include <string>
#include <string_view>
#include <vector>

namespace fisherposer::server {

class BearerAuth {
 public:
  explicit BearerAuth(std::vector<std::string> tokens) : tokens_(std::move(tokens)) {}
  bool enabled() const { return !tokens_.empty(); }

  grpc::Status Check(const grpc::CallbackServerContext& ctx) const {
    if (tokens_.empty()) return grpc::Status::OK;
    const auto& md = ctx.client_metadata();
    const auto it = md.find("authorization");
    if (it == md.end())
      return {grpc::StatusCode::UNAUTHENTICATED,
              "missing 'authorization: Bearer <token>' metadata"};
    const std::string value(it->second.data(), it->second.size());
    const std::string prefix = "Bearer ";
    if (value.compare(0, prefix.size(), prefix) != 0)
      return {grpc::StatusCode::UNAUTHENTICATED, "authorization metadata is not a bearer token"};
    if (!Accepts(value.substr(prefix.size())))
      return {grpc::StatusCode::PERMISSION_DENIED, "unknown bearer token"};
    return grpc::Status::OK;
  }

  // Whether `token` is one of the configured tokens (constant time per token).
  bool Accepts(std::string_view token) const {
    bool ok = false;
    for (const auto& t : tokens_)
      ok |= t.size() == token.size() && CRYPTO_memcmp(t.data(), token.data(), t.size()) == 0;
    return ok;
  }

 private:
  std::vector<std::string> tokens_;
};

}  // namespace fisherposer::server
