// An in-process daemon for integration tests: a small random model written to a temporary
// checkpoint, every listener on 127.0.0.1 port 0, quiet logs. Tests adjust the config first.
#pragma once

#include <torch/torch.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include "client/lib/tracking_client.h"
#include "model/checkpoint.h"
#include "server/daemon.h"
#include "tests/support/small_model_config.h"

namespace fisherposer::testing {

inline std::string WriteSmallCheckpoint(const std::string& name, uint64_t seed = 5) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("fisherposer-test-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  // Written once per process, always afresh: a file left by an earlier process with the same
  // pid may be of another format.
  static std::mutex mu;
  static std::set<std::string> written;
  std::lock_guard<std::mutex> lock(mu);
  if (written.insert(path).second) {
    torch::manual_seed(seed);
    FisherPoserNetwork net(SmallModelConfig());
    SaveCheckpoint(path, net);
  }
  return path;
}

inline server::DaemonConfig TestDaemonConfig() {
  server::DaemonConfig c;
  c.grpc_listen = "127.0.0.1:0";
  c.udp_listen = "127.0.0.1";
  c.udp_port = 0;
  c.metrics_listen = "127.0.0.1";
  c.metrics_port = 0;
  c.model_path = WriteSmallCheckpoint("small.fpck");
  c.model_threads = 1;
  c.batch_max_queue_delay_us = 500;
  c.log_level = "warn";
  // Tests send as fast as the sockets go: no rate limit, and every frame waits its turn
  // instead of being dropped as overload (live clients send at 60-120 Hz).
  c.sessions_rate_limit_hz = 0;
  c.sessions_max_pending_frames = 100000;
  return c;
}

// Client options for the test daemon's gRPC port (with a bearer token when given).
inline client::ClientOptions LocalClient(const server::Daemon& d, const std::string& token = "") {
  client::ClientOptions o;
  o.target = "127.0.0.1:" + std::to_string(d.grpc_port());
  o.token = token;
  return o;
}

// fisherposer_frames_dropped_total{reason="<reason>"} of the daemon.
inline uint64_t Drops(server::Daemon& d, const std::string& reason) {
  return d.metrics().CounterValue("fisherposer_frames_dropped_total", "reason=\"" + reason + "\"");
}

inline std::unique_ptr<server::Daemon> StartTestDaemon(const server::DaemonConfig& c) {
  auto d = std::make_unique<server::Daemon>(c, "");
  d->Start();
  return d;
}

// A test daemon with one open session and its tracker stream, counting the poses that come
// back (for adapter tests that only need "samples in, poses out").
struct StreamingSession {
  explicit StreamingSession(const std::string& room, float user_height_m = 0)
      : daemon(StartTestDaemon(TestDaemonConfig())), client(Options(*daemon)) {
    const auto status = client.Open(room, user_height_m, &ticket);
    if (!status.ok()) throw std::runtime_error("open: " + status.error_message());
    stream = client.Stream(ticket, [this](const v1::PoseFrame&) { ++poses; });
  }
  static client::ClientOptions Options(const server::Daemon& d) { return LocalClient(d); }
  std::unique_ptr<server::Daemon> daemon;
  client::TrackingClient client;
  client::SessionTicket ticket;
  std::atomic<size_t> poses{0};
  std::unique_ptr<client::TrackerStream> stream;
};

}  // namespace fisherposer::testing
