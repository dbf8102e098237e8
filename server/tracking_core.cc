#include "server/tracking_core.h"

#include <spdlog/spdlog.h>

namespace fisherposer::server {

TrackingCore::TrackingCore(const TrackingCoreOptions& options,
                           const std::function<FisherPoserNetwork()>& make_replica,
                           const Clock& clock, MetricsRegistry& metrics)
    : options_(options),
      clock_(clock),
      metrics_(metrics),
      sessions_(clock, static_cast<uint64_t>(options.idle_timeout_s * 1e9), options.max_sessions),
      workers_(options.workers, make_replica, clock, metrics,
               [this](SharedPoseResult p) { Publish(p); }),
      opened_(metrics.GetCounter("fisherposer_sessions_opened_total", "Sessions opened")),
      released_(
          metrics.GetCounter("fisherposer_sessions_released_total", "Sessions closed or reaped")),
      samples_in_(
          metrics.GetCounter("fisherposer_samples_received_total", "Tracker samples received")),
      samples_accepted_(
          metrics.GetCounter("fisherposer_samples_accepted_total", "Tracker samples accepted")),
      poses_out_(metrics.GetCounter("fisherposer_poses_published_total",
                                    "Pose frames solved and published")),
      deliveries_(metrics.GetCounter("fisherposer_pose_deliveries_total",
                                     "Pose frames handed to subscribers")),
      skipped_(metrics.GetCounter("fisherposer_frames_dropped_total",
                                  "Frames or samples dropped, by reason", "reason=\"overload\"")),
      latency_(metrics.GetHistogram("fisherposer_pipeline_latency_seconds",
                                    "Sample received to pose published",
                                    MetricsRegistry::LatencyBuckets())) {
  metrics.AddGauge("fisherposer_sessions", "Open sessions",
                   [this] { return static_cast<double>(sessions_.size()); });
  metrics.AddGauge("fisherposer_subscribers", "Attached pose streams and subscribers",
                   [this] { return static_cast<double>(hub_.size()); });
}

TrackingCore::~TrackingCore() { Stop(); }

void TrackingCore::Start() {
  workers_.WarmUp(options_.session.window);
  workers_.Start();
}

void TrackingCore::Stop() {
  stopped_ = true;
  workers_.Stop();
}

LiveSessionHandle TrackingCore::Open(const std::string& room, float user_height_m) {
  auto h = sessions_.Open(room, user_height_m);
  if (!h) return nullptr;
  {
    std::lock_guard<std::mutex> lock(h->mu);
    h->state = std::make_unique<LiveSession>(options_.session, user_height_m);
  }
  opened_.Inc();
  spdlog::get("session")->info(
      "opened {} (room '{}', height {})", h->info.id, room,
      user_height_m > 0 ? std::to_string(user_height_m) + " m" : "estimated");
  return h;
}

LiveSessionHandle TrackingCore::Resume(const std::string& id, const SessionSecret& secret) {
  auto h = sessions_.Resume(id, secret);
  if (h) spdlog::get("session")->info("resumed {}", id);
  return h;
}

bool TrackingCore::Close(const std::string& id) {
  auto h = sessions_.Close(id);
  if (!h) return false;
  Release(h, "closed");
  return true;
}

size_t TrackingCore::ReapIdle() {
  const auto reaped = sessions_.ReapIdle();
  for (const auto& h : reaped) Release(h, "reaped (idle)");
  return reaped.size();
}

void TrackingCore::Release(const LiveSessionHandle& h, const char* why) {
  released_.Inc();
  if (on_release_) on_release_(h->info.id);
  spdlog::get("session")->info("{} {}", why, h->info.id);
}

std::string_view TrackingCore::Ingest(const LiveSessionHandle& h, TrackerSample sample,
                                      uint64_t received_ns) {
  samples_in_.Inc();
  if (stopped_) {
    CountDrop("shutting_down");
    return "shutting_down";
  }
  LiveSession::IngestResult r;
  uint64_t skipped;
  {
    std::lock_guard<std::mutex> lock(h->mu);
    r = h->state->Ingest(std::move(sample), received_ns);
    skipped = h->state->TakeSkipped();
  }
  CountSkipped(skipped);
  if (r.frames_lost > 0)
    metrics_.GetCounter("fisherposer_frames_dropped_total", "", "reason=\"stalled\"")
        .Inc(r.frames_lost);
  if (!r.drop_reason.empty()) {
    CountDrop(r.drop_reason);
    return r.drop_reason;
  }
  samples_accepted_.Inc();
  if (r.submit) workers_.Submit(h);
  return {};
}

void TrackingCore::CountDrop(std::string_view reason) {
  metrics_
      .GetCounter("fisherposer_frames_dropped_total", "Frames or samples dropped, by reason",
                  "reason=\"" + std::string(reason) + "\"")
      .Inc();
}

void TrackingCore::CountSkipped(uint64_t n) {
  if (n > 0) skipped_.Inc(n);
}

void TrackingCore::Publish(const SharedPoseResult& pose) {
  poses_out_.Inc();
  if (pose->published_ns > pose->received_ns)
    latency_.Observe((pose->published_ns - pose->received_ns) * 1e-9);
  deliveries_.Inc(hub_.Publish(pose));
}

}  // namespace fisherposer::server
