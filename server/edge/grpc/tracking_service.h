// fisherposer.v1.Tracking on gRPC's callback API: unary open/close/info, the bidirectional
// tracker stream and the subscriber stream. Until the core is attached (model loaded and
// warmed up) every call but GetServerInfo answers UNAVAILABLE; after BeginShutdown new
// sessions and streams are refused and open streams end with UNAVAILABLE once flushed.
//
// Ownership: OpenSession returns a session token; Stream and CloseSession must carry it as
// `fp-session-token` metadata (PERMISSION_DENIED otherwise, before anything is touched), and
// Subscribe by session id needs it too unless the bearer token is allowed for the session's
// room. Limits: sessions per client address, streams + subscribers in total and per
// connection, session ids per Subscribe; each refusal is counted by limit. In a cluster,
// Subscribe by id and ListSessions reach the sessions of every daemon (server/cluster/), under
// the same ownership and room rules.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <mutex>
#include <string>

#include "fisherposer/v1/tracking.grpc.pb.h"
#include "server/edge/grpc/bearer_auth.h"
#include "server/edge/grpc/pose_stream_writer.h"
#include "server/edge/recording/ingress_recording.h"
#include "server/publish/remote_sessions.h"
#include "server/tracking_core.h"

namespace fisherposer::server {

// Headset streams and watchers draw on separate pools, so that watchers cannot lock
// headsets out: a Stream is refused only when its own pool is full.
struct ServiceLimits {
  size_t max_headset_streams = 512;         // Stream calls open at once (2 x sessions.max)
  size_t max_streams = 1024;                // Subscribe calls open at once, in total
  size_t max_streams_per_connection = 256;  // Stream + Subscribe per client connection
  size_t max_subscribers_per_client = 16;   // Subscribe per client address (bearer token)
  size_t max_filter_ids = 64;               // session ids in one SubscribeRequest
};

enum class StreamPool { kHeadset, kWatcher };

// Where a stream's reservation is counted (released when the stream ends).
struct StreamSlot {
  std::string connection;  // the client's peer: address and port
  std::string client;      // the client address, or the bearer token's digest with auth
  StreamPool pool = StreamPool::kWatcher;
};

struct ServiceInfo {
  std::string version, model_variant;
  int64_t model_parameters = 0;
  float model_fps = 60;
  int window = 40;
  uint32_t udp_port = 0;
};

class TrackingService final : public v1::Tracking::CallbackService {
 public:
  TrackingService(BearerAuth auth, size_t subscriber_queue, ServiceLimits limits = {},
                  MetricsRegistry* metrics = nullptr);

  // recorder may be null (no recording).
  void Attach(TrackingCore* core, const ServiceInfo& info, IngressRecorder* recorder = nullptr);
  // Sessions of other daemons (the cluster), for Subscribe by id and ListSessions; set once,
  // before serving. nullptr: this daemon alone.
  void AttachCluster(const RemoteSessions* remote);
  // Refuse new work and end every open stream with UNAVAILABLE.
  void BeginShutdown();

  grpc::ServerUnaryReactor* OpenSession(grpc::CallbackServerContext* ctx,
                                        const v1::OpenSessionRequest* req,
                                        v1::OpenSessionResponse* resp) override;
  grpc::ServerUnaryReactor* CloseSession(grpc::CallbackServerContext* ctx,
                                         const v1::CloseSessionRequest* req,
                                         v1::CloseSessionResponse* resp) override;
  grpc::ServerUnaryReactor* GetServerInfo(grpc::CallbackServerContext* ctx,
                                          const v1::ServerInfoRequest* req,
                                          v1::ServerInfo* resp) override;
  grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* ctx,
                                         const v1::ListSessionsRequest* req,
                                         v1::ListSessionsResponse* resp) override;
  grpc::ServerBidiReactor<v1::TrackerFrame, v1::PoseFrame>* Stream(
      grpc::CallbackServerContext* ctx) override;
  grpc::ServerWriteReactor<v1::PoseFrame>* Subscribe(grpc::CallbackServerContext* ctx,
                                                     const v1::SubscribeRequest* req) override;

  // gRPC's peer of a call -> the client's (the HTTP/2 guard relays every connection).
  void SetPeerResolver(std::function<std::string(const std::string&)> resolve);

  // Bookkeeping of live streams (for shutdown and the limits); used by the reactors.
  void AddStream(FinishableStream* s, const StreamSlot& slot);
  void RemoveStream(FinishableStream* s);
  size_t stream_count() const;
  void CountTokenRefusal() {
    if (refused_token_) refused_token_->Inc();
  }

 private:
  class StreamReactor;
  class SubscribeReactor;
  // OK when calls may proceed (core attached, not shutting down, token accepted).
  grpc::Status Admit(const grpc::CallbackServerContext& ctx, RoomGrant* grant = nullptr) const;
  // OK when another stream may open in this slot (counts the refusal otherwise).
  grpc::Status AdmitStream(const StreamSlot& slot);
  std::string Peer(const grpc::CallbackServerContext& ctx) const;
  StreamSlot SlotOf(const grpc::CallbackServerContext& ctx, StreamPool pool) const;

  BearerAuth auth_;
  const size_t subscriber_queue_;
  const ServiceLimits limits_;
  Counter* refused_streams_ = nullptr;
  Counter* refused_headset_streams_ = nullptr;
  Counter* refused_per_client_ = nullptr;
  Counter* refused_per_connection_ = nullptr;
  Counter* refused_filter_ = nullptr;
  Counter* refused_token_ = nullptr;
  std::atomic<TrackingCore*> core_{nullptr};
  std::atomic<const RemoteSessions*> remote_{nullptr};
  IngressRecorder* recorder_ = nullptr;
  std::atomic<bool> shutting_down_{false};
  mutable std::mutex mu_;
  ServiceInfo info_;
  std::function<std::string(const std::string&)> resolve_peer_;  // set before serving
  std::map<FinishableStream*, StreamSlot> streams_;
  // Reserved by AdmitStream: per connection, per client (watchers), per pool.
  std::map<std::string, size_t> per_connection_, per_client_;
  size_t reserved_[2] = {0, 0};
};

}  // namespace fisherposer::server
