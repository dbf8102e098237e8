#include "client/lib/replay_runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <random>
#include <thread>

#include "client/lib/resilient_session.h"
#include "client/lib/udp_tracker_sender.h"
#include "server/edge/wire/proto_conversion.h"

namespace fisherposer::client {
namespace {
using SteadyTime = std::chrono::steady_clock;

uint64_t NowNs() {
  return static_cast<uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(SteadyTime::now().time_since_epoch())
          .count());
}

// Waits until no new pose has arrived for quiet_s (the daemon has caught up), at most 30 s.
void WaitQuiet(const std::function<uint64_t()>& poses, double quiet_s) {
  const auto give_up = SteadyTime::now() + std::chrono::seconds(30);
  uint64_t last = poses();
  auto last_change = SteadyTime::now();
  while (SteadyTime::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const uint64_t now = poses();
    if (now != last) {
      last = now;
      last_change = SteadyTime::now();
    } else if (SteadyTime::now() - last_change >= std::chrono::duration<double>(quiet_s)) {
      return;
    }
  }
}

}  // namespace

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * v.size()));
  return v[std::min(v.size() - 1, rank == 0 ? 0 : rank - 1)];
}

ReplayStats RunReplay(TrackingClient& client, const std::vector<ReplayClip>& clips,
                      const ReplayRunOptions& o, const std::atomic<bool>* stop) {
  ReplayStats stats;
  if (clips.empty()) {
    stats.errors.push_back("no clips to replay");
    return stats;
  }
  std::mutex mu;
  const auto start = SteadyTime::now();
  auto session_main = [&](int k) {
    const ReplayClip& clip = clips[k % clips.size()];
    std::vector<double> latencies;
    std::atomic<uint64_t> poses{0};
    std::mutex lat_mu;
    auto on_pose = [&](const v1::PoseFrame& f) {
      ++poses;
      const auto& t = f.times();
      {
        std::lock_guard<std::mutex> lock(lat_mu);
        if (t.published_ns() >= t.received_ns())
          latencies.push_back((t.published_ns() - t.received_ns()) * 1e-6);
      }
      if (o.on_pose) o.on_pose(k, f);
    };
    const auto open_failed = [&](const grpc::Status& s) {
      std::lock_guard<std::mutex> lock(mu);
      ++stats.sessions_failed;
      stats.errors.push_back("open: " + s.error_message());
    };
    SessionTicket ticket;
    std::unique_ptr<ResilientSession> resilient;
    if (o.reconnect && o.transport != "udp") {
      resilient = std::make_unique<ResilientSession>(client, o.room, o.user_height_m, on_pose);
      if (auto s = resilient->Open(); !s.ok()) return open_failed(s);
    } else if (auto s = client.Open(o.room, o.user_height_m, &ticket); !s.ok()) {
      return open_failed(s);
    }
    std::unique_ptr<TrackerStream> stream;
    std::unique_ptr<Subscription> subscription;
    std::unique_ptr<UdpTrackerSender> udp;
    if (resilient) {
      // frames go through resilient->Send
    } else if (o.transport == "udp") {
      subscription = client.Subscribe({ticket.id}, "", on_pose, {ticket});
      udp = std::make_unique<UdpTrackerSender>(o.udp_host, static_cast<uint16_t>(ticket.udp_port),
                                               ticket);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // let the subscription attach
    } else {
      stream = client.Stream(ticket, on_pose);
    }
    const double duration = clip.samples.back().sample_time_ns * 1e-9 + 1.0 / clip.rate_hz;
    const uint64_t t0 = NowNs();
    const auto pace0 = SteadyTime::now();
    uint64_t sent = 0, failures = 0, seq = 0, lost = 0;
    std::minstd_rand loss_rng(static_cast<unsigned>(k + 1));
    v1::TrackerFrame frame;
    for (int loop = 0;; ++loop) {
      bool done = false;
      for (const auto& sample : clip.samples) {
        if (stop && *stop) {
          done = true;
          break;
        }
        const double t = loop * duration + sample.sample_time_ns * 1e-9;
        if (o.seconds > 0 && t >= o.seconds) {
          done = true;
          break;
        }
        if (o.realtime)
          std::this_thread::sleep_until(pace0 +
                                        std::chrono::nanoseconds(static_cast<int64_t>(t * 1e9)));
        server::TrackerSample s = sample;
        s.sample_time_ns = t0 + static_cast<uint64_t>(t * 1e9);
        s.sequence = ++seq;
        frame.Clear();
        server::ToProto(s, ticket.id, &frame);
        if (udp && o.udp_loss > 0 && loss_rng() < o.udp_loss * loss_rng.max()) {
          ++lost;  // dropped on the "network"
          continue;
        }
        const bool ok = resilient ? resilient->Send(frame)
                        : udp     ? udp->Send(frame)
                                  : stream->Send(frame);
        ok ? ++sent : ++failures;
        if (!ok && stream) {
          done = true;
          break;
        }
      }
      if (done || o.seconds <= 0) break;
    }
    WaitQuiet([&] { return poses.load(); }, o.drain_s);
    grpc::Status status;
    if (stream) {
      stream->CloseSending();
      status = stream->Finish();
    }
    if (resilient) {
      if (resilient->reconnects() > 0) {
        std::lock_guard<std::mutex> lock(mu);
        stats.reconnects += resilient->reconnects();
      }
      status = resilient->fatal();
      resilient->Close();
    } else {
      client.Close(ticket);
    }
    if (subscription) {
      subscription->Cancel();
      subscription->Wait();
    }
    std::lock_guard<std::mutex> lock(mu);
    stats.sent += sent;
    stats.send_failures += failures;
    stats.lost += lost;
    stats.poses += poses;
    stats.latency_ms.insert(stats.latency_ms.end(), latencies.begin(), latencies.end());
    if (!status.ok())
      stats.errors.push_back("session " + (resilient ? resilient->session_id() : ticket.id) + ": " +
                             status.error_message());
  };
  std::vector<std::thread> threads;
  for (int k = 0; k < o.sessions; ++k) threads.emplace_back(session_main, k);
  for (auto& t : threads) t.join();
  stats.wall_s = std::chrono::duration<double>(SteadyTime::now() - start).count();
  return stats;
}

ReplayStats ReplayRecording(TrackingClient& client,
                            const std::vector<server::RecordedFrame>& frames,
                            const ReplayRunOptions& o) {
  ReplayStats stats;
  SessionTicket ticket;
  if (auto s = client.Open(o.room, o.user_height_m, &ticket); !s.ok()) {
    stats.sessions_failed = 1;
    stats.errors.push_back("open: " + s.error_message());
    return stats;
  }
  std::mutex mu;
  auto stream = client.Stream(ticket, [&](const v1::PoseFrame& f) {
    std::lock_guard<std::mutex> lock(mu);
    ++stats.poses;
    const auto& t = f.times();
    if (t.published_ns() >= t.received_ns())
      stats.latency_ms.push_back((t.published_ns() - t.received_ns()) * 1e-6);
    if (o.on_pose) o.on_pose(0, f);
  });
  const auto start = SteadyTime::now();
  const uint64_t first = frames.empty() ? 0 : frames.front().received_ns;
  for (const auto& r : frames) {
    if (o.realtime)
      std::this_thread::sleep_until(start + std::chrono::nanoseconds(r.received_ns - first));
    v1::TrackerFrame f = r.frame;
    f.set_session_id(ticket.id);
    if (!stream->Send(f)) {
      ++stats.send_failures;
      break;
    }
    ++stats.sent;
  }
  WaitQuiet(
      [&] {
        std::lock_guard<std::mutex> lock(mu);
        return stats.poses;
      },
      o.drain_s);
  stream->CloseSending();
  const auto status = stream->Finish();
  if (!status.ok()) stats.errors.push_back("stream: " + status.error_message());
  client.Close(ticket);
  stats.wall_s = std::chrono::duration<double>(SteadyTime::now() - start).count();
  return stats;
}

}  // namespace fisherposer::client
