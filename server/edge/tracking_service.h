// fisherposer.v1.Tracking on gRPC's callback API: unary open/close/info, the bidirectional
// tracker stream and the subscriber stream. Until the core is attached (model loaded and
// warmed up) every call but GetServerInfo answers UNAVAILABLE; after BeginShutdown new
// sessions and streams are refused and open streams end with UNAVAILABLE once flushed.
#pragma once

#include <atomic>
#include <mutex>
#include <set>
#include <string>

#include "fisherposer/v1/tracking.grpc.pb.h"
#include "server/edge/bearer_auth.h"
#include "server/edge/ingress_recording.h"
#include "server/edge/pose_stream_writer.h"
#include "server/tracking_core.h"

namespace fisherposer::server {

struct ServiceInfo {
  std::string version, model_variant;
  int64_t model_parameters = 0;
  float model_fps = 60;
  int window = 40;
  uint32_t udp_port = 0;
};

class TrackingService final : public v1::Tracking::CallbackService {
 public:
  TrackingService(BearerAuth auth, size_t subscriber_queue);

  // recorder may be null (no recording).
  void Attach(TrackingCore* core, const ServiceInfo& info, IngressRecorder* recorder = nullptr);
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
  grpc::ServerBidiReactor<v1::TrackerFrame, v1::PoseFrame>* Stream(
      grpc::CallbackServerContext* ctx) override;
  grpc::ServerWriteReactor<v1::PoseFrame>* Subscribe(grpc::CallbackServerContext* ctx,
                                                     const v1::SubscribeRequest* req) override;

  // Bookkeeping of live streams (for shutdown); used by the reactors.
  void AddStream(FinishableStream* s);
  void RemoveStream(FinishableStream* s);

 private:
  class StreamReactor;
  class SubscribeReactor;
  // OK when calls may proceed (core attached, not shutting down, token accepted).
  grpc::Status Admit(const grpc::CallbackServerContext& ctx) const;

  BearerAuth auth_;
  const size_t subscriber_queue_;
  std::atomic<TrackingCore*> core_{nullptr};
  IngressRecorder* recorder_ = nullptr;
  std::atomic<bool> shutting_down_{false};
  mutable std::mutex mu_;
  ServiceInfo info_;
  std::set<FinishableStream*> streams_;
};

}  // namespace fisherposer::server
