#include "server/edge/tracking_service.h"

#include <spdlog/spdlog.h>

#include <cstring>

namespace fisherposer::server {
namespace {

grpc::ServerUnaryReactor* Done(grpc::CallbackServerContext* ctx, const grpc::Status& status) {
  auto* r = ctx->DefaultReactor();
  r->Finish(status);
  return r;
}

}  // namespace

// What both stream reactors share: registration with the service (for shutdown), the
// slow-reader drop counter, and leaving the hub and the service when gRPC is done with them.
template <typename Reactor>
class ServiceStream : public PoseStreamWriter<Reactor> {
 public:
  ServiceStream(TrackingService& service, TrackingCore& core, size_t capacity)
      : PoseStreamWriter<Reactor>(
            capacity, core.metrics().GetCounter("fisherposer_subscriber_frames_dropped_total",
                                                "Pose frames a slow reader lost (oldest first)")),
        service_(service),
        core_(core) {
    service_.AddStream(this);
  }
  void OnDone() override {
    if (token_) core_.hub().Remove(token_);
    this->DetachSink();
    service_.RemoveStream(this);
    delete this;
  }

 protected:
  void Attach(SubscriptionFilter filter) {
    token_ = core_.hub().Add(std::move(filter), this->sink());
  }
  TrackingService& service_;
  TrackingCore& core_;

 private:
  PoseHub::Token token_ = 0;
};

// The client's tracker stream: the first frame names the session (opened beforehand); every
// frame goes through the core; the session's own poses come back on the same stream.
class TrackingService::StreamReactor final
    : public ServiceStream<grpc::ServerBidiReactor<v1::TrackerFrame, v1::PoseFrame>> {
 public:
  StreamReactor(TrackingService& service, TrackingCore& core, size_t capacity,
                IngressRecorder* recorder)
      : ServiceStream(service, core, capacity), recorder_(recorder) {
    StartRead(&in_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {  // client half-closed (or the call is over)
      RequestFinish(grpc::Status::OK);
      return;
    }
    if (finish_requested()) return;
    const uint64_t received = core_.clock().NowNs();
    if (!session_) {
      session_ = core_.Touch(in_.session_id());
      if (!session_) {
        RequestFinish({grpc::StatusCode::NOT_FOUND,
                       "unknown session '" + in_.session_id() + "' (open it first)"});
        return;
      }
      SubscriptionFilter filter;
      filter.session_ids.insert(session_->info.id);
      Attach(std::move(filter));
    } else if (in_.session_id() != session_->info.id) {
      RequestFinish({grpc::StatusCode::INVALID_ARGUMENT, "a stream carries one session; got '" +
                                                             in_.session_id() + "' after '" +
                                                             session_->info.id + "'"});
      return;
    } else if (!core_.Touch(session_->info.id)) {
      RequestFinish(
          {grpc::StatusCode::NOT_FOUND, "session " + session_->info.id + " was closed or reaped"});
      return;
    }
    if (recorder_) recorder_->Record(session_->info.id, in_, received);
    core_.Ingest(session_, FromProto(in_), received);  // bad samples are counted drops
    StartRead(&in_);
  }

 private:
  IngressRecorder* recorder_;
  v1::TrackerFrame in_;
  LiveSessionHandle session_;
};

class TrackingService::SubscribeReactor final
    : public ServiceStream<grpc::ServerWriteReactor<v1::PoseFrame>> {
 public:
  SubscribeReactor(TrackingService& service, TrackingCore& core, size_t capacity,
                   SubscriptionFilter filter)
      : ServiceStream(service, core, capacity) {
    Attach(std::move(filter));
  }
  void OnCancel() override { RequestFinish({grpc::StatusCode::CANCELLED, "subscriber cancelled"}); }
};

TrackingService::TrackingService(BearerAuth auth, size_t subscriber_queue)
    : auth_(std::move(auth)), subscriber_queue_(subscriber_queue) {}

void TrackingService::Attach(TrackingCore* core, const ServiceInfo& info,
                             IngressRecorder* recorder) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    info_ = info;
    recorder_ = recorder;
  }
  core_ = core;
}

grpc::Status TrackingService::Admit(const grpc::CallbackServerContext& ctx) const {
  if (shutting_down_) return {grpc::StatusCode::UNAVAILABLE, "server shutting down"};
  if (!core_) return {grpc::StatusCode::UNAVAILABLE, "model loading; retry shortly"};
  return auth_.Check(ctx);
}

grpc::ServerUnaryReactor* TrackingService::OpenSession(grpc::CallbackServerContext* ctx,
                                                       const v1::OpenSessionRequest* req,
                                                       v1::OpenSessionResponse* resp) {
  if (auto s = Admit(*ctx); !s.ok()) return Done(ctx, s);
  TrackingCore& core = *core_;
  const float height = req->user_height_m();
  if (!std::isfinite(height) || height < 0 || (height > 0 && (height < 0.5f || height > 2.6f)))
    return Done(ctx, {grpc::StatusCode::INVALID_ARGUMENT,
                      "user_height_m must be 0 (estimate) or 0.5..2.6 m"});
  if (req->room().size() > 128)
    return Done(ctx, {grpc::StatusCode::INVALID_ARGUMENT, "room name over 128 bytes"});
  LiveSessionHandle h;
  if (!req->resume_session_id().empty()) {
    SessionSecret secret{};
    if (req->resume_secret().size() != secret.size())
      return Done(ctx, {grpc::StatusCode::INVALID_ARGUMENT, "resume_secret must be 32 bytes"});
    std::memcpy(secret.data(), req->resume_secret().data(), secret.size());
    h = core.Resume(req->resume_session_id(), secret);
    if (!h)
      return Done(
          ctx, {grpc::StatusCode::NOT_FOUND, "no open session with that id and secret (reaped?)"});
  } else {
    h = core.Open(req->room(), height);
    if (!h) return Done(ctx, {grpc::StatusCode::RESOURCE_EXHAUSTED, "session table full"});
  }
  resp->set_session_id(h->info.id);
  resp->set_udp_secret(
      std::string(reinterpret_cast<const char*>(h->info.secret.data()), h->info.secret.size()));
  {
    std::lock_guard<std::mutex> lock(mu_);
    resp->set_udp_port(info_.udp_port);
    resp->set_model_fps(info_.model_fps);
  }
  return Done(ctx, grpc::Status::OK);
}

grpc::ServerUnaryReactor* TrackingService::CloseSession(grpc::CallbackServerContext* ctx,
                                                        const v1::CloseSessionRequest* req,
                                                        v1::CloseSessionResponse*) {
  if (!core_) return Done(ctx, {grpc::StatusCode::UNAVAILABLE, "model loading; retry shortly"});
  if (auto s = auth_.Check(*ctx); !s.ok()) return Done(ctx, s);
  if (!core_.load()->Close(req->session_id()))
    return Done(ctx, {grpc::StatusCode::NOT_FOUND, "no open session '" + req->session_id() + "'"});
  return Done(ctx, grpc::Status::OK);
}

grpc::ServerUnaryReactor* TrackingService::GetServerInfo(grpc::CallbackServerContext* ctx,
                                                         const v1::ServerInfoRequest*,
                                                         v1::ServerInfo* resp) {
  std::lock_guard<std::mutex> lock(mu_);
  resp->set_version(info_.version);
  resp->set_model_variant(info_.model_variant);
  resp->set_model_parameters(info_.model_parameters);
  resp->set_model_fps(info_.model_fps);
  resp->set_window(info_.window);
  return Done(ctx, grpc::Status::OK);
}

namespace {
// A reactor that only reports a status (refused before any stream state exists).
template <typename Base>
class RefusedStream final : public Base {
 public:
  explicit RefusedStream(const grpc::Status& s) { this->Finish(s); }
  void OnDone() override { delete this; }
};
}  // namespace

grpc::ServerBidiReactor<v1::TrackerFrame, v1::PoseFrame>* TrackingService::Stream(
    grpc::CallbackServerContext* ctx) {
  if (auto s = Admit(*ctx); !s.ok())
    return new RefusedStream<grpc::ServerBidiReactor<v1::TrackerFrame, v1::PoseFrame>>(s);
  return new StreamReactor(*this, *core_, subscriber_queue_, recorder_);
}

grpc::ServerWriteReactor<v1::PoseFrame>* TrackingService::Subscribe(
    grpc::CallbackServerContext* ctx, const v1::SubscribeRequest* req) {
  if (auto s = Admit(*ctx); !s.ok())
    return new RefusedStream<grpc::ServerWriteReactor<v1::PoseFrame>>(s);
  SubscriptionFilter filter;
  for (const auto& id : req->session_ids()) filter.session_ids.insert(id);
  filter.room = req->room();
  if (filter.session_ids.empty() && filter.room.empty())
    return new RefusedStream<grpc::ServerWriteReactor<v1::PoseFrame>>(
        {grpc::StatusCode::INVALID_ARGUMENT, "subscribe to session_ids or a room"});
  return new SubscribeReactor(*this, *core_, subscriber_queue_, std::move(filter));
}

void TrackingService::AddStream(FinishableStream* s) {
  std::lock_guard<std::mutex> lock(mu_);
  streams_.insert(s);
}

void TrackingService::RemoveStream(FinishableStream* s) {
  std::lock_guard<std::mutex> lock(mu_);
  streams_.erase(s);
}

void TrackingService::BeginShutdown() {
  shutting_down_ = true;
  std::lock_guard<std::mutex> lock(mu_);
  for (auto* s : streams_)
    s->RequestFinish({grpc::StatusCode::UNAVAILABLE, "server shutting down"});
}

}  // namespace fisherposer::server
