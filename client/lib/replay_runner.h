// Drives N concurrent fake sessions from replay clips: each session opens, streams its clip's
// tracker frames over gRPC (or UDP, with its poses received through a subscription) at the
// clip's real-time pace or as fast as possible, and collects its poses and the daemon's
// stage times. The replay command and the load generator (bench) both run on it.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "client/lib/replay_source.h"
#include "client/lib/tracking_client.h"
#include "server/edge/recording/ingress_recording.h"

namespace fisherposer::client {

struct ReplayRunOptions {
  int sessions = 1;
  std::string transport = "grpc";  // grpc or udp
  std::string udp_host = "127.0.0.1";
  double udp_loss = 0;  // fraction of datagrams not sent (a lossy network, for soak tests)
  bool realtime = true;
  double seconds = 0;  // > 0: loop clips until this long; 0: each session plays its clip once
  std::string room = "replay";
  float user_height_m = 0;  // 0: the daemon estimates it
  double drain_s = 1.0;     // after sending, wait until no pose arrived for this long
  // gRPC transport: survive a daemon restart (ResilientSession: resume, else a new session,
  // with backoff; frames sent meanwhile count as send failures). Off: a broken stream ends
  // the session's replay.
  bool reconnect = false;
  // Called from gRPC's callback threads (streams) or a subscription's reader thread (UDP):
  // keep it short and thread-safe.
  std::function<void(int session, const v1::PoseFrame&)> on_pose;
};

struct ReplayStats {
  uint64_t sent = 0, send_failures = 0, poses = 0, sessions_failed = 0;
  uint64_t lost = 0;               // datagrams left out by udp_loss
  uint64_t reconnects = 0;         // with reconnect: new streams after the daemon went away
  std::vector<double> latency_ms;  // received -> published, per pose (server stage times)
  double wall_s = 0;
  std::vector<std::string> errors;
};

ReplayStats RunReplay(TrackingClient& client, const std::vector<ReplayClip>& clips,
                      const ReplayRunOptions& options, const std::atomic<bool>* stop = nullptr);

// A recorded session (server/edge/recording/ingress_recording.h) into a new session, frame for
// frame as recorded (sample times, sequence numbers, flags and any bad samples unchanged; only the
// session id is replaced), paced by the recorded receive times or as fast as possible.
ReplayStats ReplayRecording(TrackingClient& client,
                            const std::vector<server::RecordedFrame>& frames,
                            const ReplayRunOptions& options);

// p in [0, 100] of unsorted values (nearest rank); 0 for none.
double Percentile(std::vector<double> values, double p);

}  // namespace fisherposer::client
