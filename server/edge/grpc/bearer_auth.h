// Bearer-token check on gRPC calls: `authorization: Bearer <token>` metadata against the
// TokenPolicy of the config (room scopes, constant-time compare). No tokens configured = auth
// off (every room granted). The HTTP side uses the policy for the web viewer's ?token=.
#pragma once

#include <grpcpp/grpcpp.h>

#include <string>
#include <vector>

#include "server/auth/token_policy.h"

namespace fisherposer::server {

class BearerAuth {
 public:
  explicit BearerAuth(const std::vector<std::string>& entries) : policy_(entries) {}
  bool enabled() const { return policy_.enabled(); }
  const TokenPolicy& policy() const { return policy_; }

  // OK and the caller's grant, or UNAUTHENTICATED / PERMISSION_DENIED.
  grpc::Status Check(const grpc::CallbackServerContext& ctx, RoomGrant* grant = nullptr) const {
    if (!policy_.enabled()) {
      if (grant) *grant = RoomGrant{};
      return grpc::Status::OK;
    }
    const auto& md = ctx.client_metadata();
    const auto it = md.find("authorization");
    if (it == md.end())
      return {grpc::StatusCode::UNAUTHENTICATED,
              "missing 'authorization: Bearer <token>' metadata"};
    const std::string value(it->second.data(), it->second.size());
    const std::string prefix = "Bearer ";
    if (value.compare(0, prefix.size(), prefix) != 0)
      return {grpc::StatusCode::UNAUTHENTICATED, "authorization metadata is not a bearer token"};
    const auto g = policy_.Lookup(std::string_view(value).substr(prefix.size()));
    if (!g) return {grpc::StatusCode::PERMISSION_DENIED, "unknown bearer token"};
    if (grant) *grant = *g;
    return grpc::Status::OK;
  }

 private:
  TokenPolicy policy_;
};

}  // namespace fisherposer::server
