// The daemon as an attacker and a flaky network treat it (issue 37), each finding as a test
// that failed before its fix: HTTP/2 rapid reset, slow HTTP clients, watchers locking
// headsets out, log forging, a UDP sender that restarts its sequence numbers, untracked
// devices with zero poses, recordings that lose their tail, poses that stall under a healthy
// daemon. Loopback only; every loop is bounded.
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "client/lib/tracking_client.h"
#include "client/lib/udp_tracker_sender.h"
#include "server/edge/grpc/http2_frame_scanner.h"
#include "server/edge/grpc/http2_guard.h"
#include "server/edge/recording/ingress_recording.h"
#include "server/health/pose_gap_monitor.h"
#include "server/logging/escaping_sink.h"
#include "server/net/anti_replay_window.h"
#include "server/session/sample_validation.h"
#include "server/tracking_core.h"
#include "tests/support/http_get.h"
#include "tests/support/raw_http2_client.h"
#include "tests/support/test_daemon.h"
#include "tests/support/wait_for.h"
#include "tests/support/walk_frames.h"

namespace fisherposer {
namespace {

using client::SessionTicket;
using client::TrackingClient;
using testing::Frame;
using testing::HttpGet;
using testing::StartTestDaemon;
using testing::TestDaemonConfig;
using testing::WaitFor;
using testing::WalkClip;
namespace asio = boost::asio;

double RssMb() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      double kb = 0;
      in >> kb;
      return kb / 1024;
    }
  }
  return 0;
}

uint64_t Ended(server::Daemon& d) {
  uint64_t n = 0;
  for (const char* limit :
       {"grpc.max_new_streams_per_s", "grpc.max_resets_per_s", "grpc.max_control_frames_per_s"})
    n += d.metrics().CounterValue("fisherposer_http2_connections_ended_total",
                                  std::string("limit=\"") + limit + "\"");
  return n;
}

TEST(Http2FrameScanner, FollowsFramesAcrossArbitraryChunks) {
  std::string bytes = "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";
  testing::AppendHttp2Frame(bytes, server::kHttp2Settings, 0, 0, "");
  testing::AppendHttp2Frame(bytes, server::kHttp2Headers, 0x4, 1, std::string(300, 'h'));
  testing::AppendHttp2Frame(bytes, server::kHttp2RstStream, 0, 1, std::string(4, '\0'));
  for (size_t chunk : {size_t{1}, size_t{7}, size_t{64}, bytes.size()}) {
    server::Http2FrameScanner scanner(true);
    std::vector<server::Http2FrameHeader> seen;
    for (size_t at = 0; at < bytes.size(); at += chunk) {
      const size_t n = std::min(chunk, bytes.size() - at);
      ASSERT_TRUE(scanner.Feed(reinterpret_cast<const uint8_t*>(bytes.data()) + at, n,
                               [&](const server::Http2FrameHeader& h) { seen.push_back(h); }));
    }
    ASSERT_EQ(seen.size(), 3u) << chunk;
    EXPECT_EQ(seen[1].type, server::kHttp2Headers);
    EXPECT_EQ(seen[1].length, 300u);
    EXPECT_EQ(seen[2].type, server::kHttp2RstStream);
    EXPECT_EQ(seen[2].stream_id, 1u);
    EXPECT_TRUE(scanner.AtFrameBoundary());
  }
  server::Http2FrameScanner not_http2(true);
  const std::string get = "GET / HTTP/1.1\r\n";
  EXPECT_FALSE(not_http2.Feed(reinterpret_cast<const uint8_t*>(get.data()), get.size(),
                              [](const server::Http2FrameHeader&) {}));
}

// 20 000 stream open/cancel pairs on one connection, before any authentication, while a
// headset streams on another: the guard ends the attacker's connection, memory stays put,
// the headset's poses keep coming, and a well-behaved client still gets served.
TEST(Abuse, RapidResetEndsTheConnectionAndBoundsMemory) {
  auto cfg = TestDaemonConfig();
  cfg.auth_tokens = {"secret"};
  auto d = StartTestDaemon(cfg);
  TrackingClient c(testing::LocalClient(*d, "secret"));
  SessionTicket t;
  ASSERT_TRUE(c.Open("", 1.7f, &t).ok());
  std::atomic<size_t> poses{0};
  auto stream = c.Stream(t, [&](const v1::PoseFrame&) { ++poses; });
  const auto clip = WalkClip(600);
  std::atomic<bool> stop{false};
  std::atomic<double> longest_gap_s{0};
  std::thread headset([&] {
    size_t last_poses = 0;
    auto last_change = std::chrono::steady_clock::now();
    for (size_t k = 0; k < 600 && !stop; ++k) {
      stream->Send(Frame(clip, k, t.id));
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      const auto now = std::chrono::steady_clock::now();
      if (poses != last_poses) {
        last_poses = poses;
        last_change = now;
      } else if (k > 30) {
        longest_gap_s = std::max<double>(longest_gap_s,
                                         std::chrono::duration<double>(now - last_change).count());
      }
    }
  });
  ASSERT_TRUE(WaitFor([&] { return poses > 10; }));
  const double rss_before = RssMb();
  const auto r = testing::RapidReset(static_cast<uint16_t>(d->grpc_port()), 20000,
                                     std::chrono::milliseconds(3000), "127.0.0.9");
  // Reconnecting for a fresh burst: refused during the cool-down.
  const auto again_attacker = testing::RapidReset(static_cast<uint16_t>(d->grpc_port()), 20000,
                                                  std::chrono::milliseconds(500), "127.0.0.9");
  const double rss_after = RssMb();
  stop = true;
  headset.join();
  EXPECT_TRUE(r.goaway || r.closed) << "the attacker's connection stayed open";
  EXPECT_GE(Ended(*d), 1u);
  EXPECT_TRUE(again_attacker.closed);
  EXPECT_GE(
      d->metrics().CounterValue("fisherposer_refused_total", "limit=\"grpc.abuse_cooldown_s\""),
      1u);
  EXPECT_LT(rss_after - rss_before, 100.0) << "RSS grew by " << rss_after - rss_before << " MB";
  EXPECT_LT(longest_gap_s, 0.25) << "the headset's poses stopped";
  EXPECT_LT(r.seconds, 10.0);
  std::printf(
      "rapid reset: %zu pairs sent before the connection ended (GOAWAY %s), RSS %+.1f MB, "
      "longest pose gap %.0f ms\n",
      r.pairs_sent, r.goaway ? "seen" : "not read", rss_after - rss_before,
      1000 * longest_gap_s.load());
  // Served as before: a new client, the same session's owner.
  TrackingClient again(testing::LocalClient(*d, "secret"));
  SessionTicket t2;
  EXPECT_TRUE(again.Open("", 1.7f, &t2).ok());
  stream->CloseSending();
  stream->Finish();
}

// Raw socket helpers.
std::unique_ptr<asio::ip::tcp::socket> ConnectFrom(asio::io_context& io, const char* source,
                                                   int port) {
  auto s = std::make_unique<asio::ip::tcp::socket>(io);
  s->open(asio::ip::tcp::v4());
  s->bind({asio::ip::make_address(source), 0});
  s->connect({asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(port)});
  return s;
}

// Reads until the server closes, at most `wait`; true when it closed.
bool ClosedWithin(asio::ip::tcp::socket& s, std::chrono::milliseconds wait) {
  s.non_blocking(true);
  const auto deadline = std::chrono::steady_clock::now() + wait;
  char buf[1024];
  while (std::chrono::steady_clock::now() < deadline) {
    boost::system::error_code ec;
    s.read_some(asio::buffer(buf), ec);
    if (ec && ec != asio::error::would_block) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// The guard in front of a plain listener: connections per address are capped, and the
// upstream side's peer maps back to the client's own address and port.
TEST(Abuse, GuardCapsConnectionsPerAddressAndKnowsEachClient) {
  asio::io_context io;
  asio::ip::tcp::acceptor upstream(io, {asio::ip::make_address("127.0.0.1"), 0});
  server::MetricsRegistry m;
  server::Http2GuardOptions o;
  o.upstream_port = upstream.local_endpoint().port();
  o.max_connections_per_address = 2;
  server::Http2Guard guard(o, m);
  auto c1 = ConnectFrom(io, "127.0.0.6", guard.port());
  asio::ip::tcp::socket u1(io);
  upstream.accept(u1);
  const std::string seen_by_grpc = "ipv4:127.0.0.1:" + std::to_string(u1.remote_endpoint().port());
  ASSERT_TRUE(WaitFor([&] { return guard.ClientPeer(seen_by_grpc) != seen_by_grpc; }));
  EXPECT_EQ(guard.ClientPeer(seen_by_grpc),
            "ipv4:127.0.0.6:" + std::to_string(c1->local_endpoint().port()));
  EXPECT_EQ(guard.ClientPeer("ipv4:10.1.2.3:5"), "ipv4:10.1.2.3:5");  // not through the guard
  auto c2 = ConnectFrom(io, "127.0.0.6", guard.port());
  auto c3 = ConnectFrom(io, "127.0.0.6", guard.port());
  EXPECT_TRUE(ClosedWithin(*c3, std::chrono::milliseconds(1000)));
  EXPECT_EQ(
      m.CounterValue("fisherposer_refused_total", "limit=\"grpc.max_connections_per_address\""),
      1u);
  auto other = ConnectFrom(io, "127.0.0.7", guard.port());  // another address is let in
  EXPECT_FALSE(ClosedWithin(*other, std::chrono::milliseconds(300)));
  // Not HTTP/2: closed, counted.
  asio::write(*other, asio::buffer(std::string("GET / HTTP/1.1\r\n\r\n")));
  EXPECT_TRUE(ClosedWithin(*other, std::chrono::milliseconds(1000)));
  EXPECT_EQ(m.CounterValue("fisherposer_http2_connections_ended_total", "limit=\"not_http2\""), 1u);
}

std::string GetFrom(const char* source, int port, const std::string& request) {
  asio::io_context io;
  auto s = ConnectFrom(io, source, port);
  asio::write(*s, asio::buffer(request));
  std::string out;
  boost::system::error_code ec;
  char buf[4096];
  for (;;) {
    const size_t n = s->read_some(asio::buffer(buf), ec);
    out.append(buf, n);
    if (ec) break;
  }
  return out;
}

TEST(Abuse, SlowHttpClientsCannotBlockHealth) {
  auto cfg = TestDaemonConfig();
  cfg.http_request_timeout_s = 1;
  cfg.http_max_connections_per_address = 8;
  auto d = StartTestDaemon(cfg);
  const int port = d->metrics_port();
  asio::io_context io;
  // 64 unfinished requests from one address: only 8 get a connection, and those are cut off
  // once their request has taken request_timeout_s.
  std::vector<std::unique_ptr<asio::ip::tcp::socket>> slow;
  for (int k = 0; k < 64; ++k) {
    slow.push_back(ConnectFrom(io, "127.0.0.1", port));
    boost::system::error_code ec;
    asio::write(*slow.back(), asio::buffer(std::string("GET /metrics HTTP/1.1\r\nHost: x")), ec);
  }
  // Health from another address answers at once, while they are held.
  const auto start = std::chrono::steady_clock::now();
  const std::string health = GetFrom(
      "127.0.0.2", port, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  EXPECT_NE(health.find("200 OK"), std::string::npos) << health;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 2.0);
  EXPECT_GE(d->metrics().CounterValue("fisherposer_refused_total",
                                      "limit=\"http.max_connections_per_address\""),
            56u);
  // The slow requests are cut off after about a second, not 30.
  EXPECT_TRUE(ClosedWithin(*slow.front(), std::chrono::milliseconds(2500)));
  // An idle kept-alive connection is left alone for its idle time, not the request's.
  auto idle = ConnectFrom(io, "127.0.0.3", port);
  EXPECT_FALSE(ClosedWithin(*idle, std::chrono::milliseconds(1500)));
}

TEST(Abuse, OversizedBodiesGet413AndUnknownHostsGet421) {
  auto d = StartTestDaemon(TestDaemonConfig());
  const int port = d->metrics_port();
  const std::string body(20000, 'x');
  const std::string big = "POST /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: " +
                          std::to_string(body.size()) + "\r\n\r\n" + body;
  EXPECT_NE(HttpGet(port, "", big).find("413"), std::string::npos);
  for (const char* path : {"/metrics", "/healthz", "/viewer/"}) {
    const std::string evil =
        std::string("GET ") + path + " HTTP/1.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n";
    EXPECT_NE(HttpGet(port, "", evil).find("421"), std::string::npos) << path;
  }
  EXPECT_NE(HttpGet(port, "/healthz").find("200 OK"), std::string::npos);  // Host: localhost
}

TEST(Abuse, ViewerWebSocketsCountAsHttpConnections) {
  auto cfg = TestDaemonConfig();
  cfg.http_max_connections_per_address = 3;
  auto d = StartTestDaemon(cfg);
  const int port = d->metrics_port();
  const auto gauge = [&] {
    const std::string m = HttpGet(port, "/metrics");
    const auto at = m.find("\nfisherposer_http_connections ");
    return at == std::string::npos ? -1.0 : std::stod(m.substr(at + 30));
  };
  asio::io_context io;
  std::vector<std::unique_ptr<asio::ip::tcp::socket>> viewers;
  for (int k = 0; k < 3; ++k) {
    viewers.push_back(ConnectFrom(io, "127.0.0.4", port));
    asio::write(*viewers.back(),
                asio::buffer(std::string("GET /viewer/ws HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                         "Connection: Upgrade\r\nUpgrade: websocket\r\n"
                                         "Sec-WebSocket-Version: 13\r\n"
                                         "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n")));
    char buf[256];
    viewers.back()->read_some(asio::buffer(buf));  // 101 Switching Protocols
  }
  ASSERT_TRUE(WaitFor([&] { return gauge() >= 3; })) << gauge();  // + the /metrics request
  // A fourth viewer from the same address is refused: the open WebSockets hold their slots.
  auto fourth = ConnectFrom(io, "127.0.0.4", port);
  EXPECT_TRUE(ClosedWithin(*fourth, std::chrono::milliseconds(1000)));
  viewers.clear();
  ASSERT_TRUE(WaitFor([&] { return gauge() <= 1; })) << gauge();
}

TEST(Abuse, WatchersCannotLockHeadsetsOut) {
  auto cfg = TestDaemonConfig();
  cfg.subscribers_max = 4;
  cfg.subscribers_max_per_client = 3;
  cfg.auth_tokens = {"watcher-1", "watcher-2", "headset"};  // with auth: quotas by token
  auto d = StartTestDaemon(cfg);
  TrackingClient watcher(testing::LocalClient(*d, "watcher-1"));
  std::vector<std::unique_ptr<client::Subscription>> subs;
  for (int k = 0; k < 3; ++k) subs.push_back(watcher.Subscribe({}, "empty", nullptr));
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 3; }));
  // Past its own quota a client is refused...
  auto over = watcher.Subscribe({}, "empty", nullptr);
  EXPECT_EQ(over->Wait().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(d->metrics().CounterValue("fisherposer_refused_total",
                                      "limit=\"subscribers.max_per_client\""),
            1u);
  // ...another token has its own quota, up to the watchers' pool...
  TrackingClient watcher2(testing::LocalClient(*d, "watcher-2"));
  subs.push_back(watcher2.Subscribe({}, "empty", nullptr));
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 4; }));
  auto full = watcher2.Subscribe({}, "empty", nullptr);
  EXPECT_EQ(full->Wait().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // ...and with every watcher slot taken, a headset still streams.
  TrackingClient headset(testing::LocalClient(*d, "headset"));
  SessionTicket t;
  ASSERT_TRUE(headset.Open("", 1.7f, &t).ok());
  std::atomic<size_t> poses{0};
  auto stream = headset.Stream(t, [&](const v1::PoseFrame&) { ++poses; });
  const auto clip = WalkClip(40);
  for (size_t k = 0; k < 40; ++k) ASSERT_TRUE(stream->Send(Frame(clip, k, t.id)));
  ASSERT_TRUE(WaitFor([&] { return poses >= 20; }));
  stream->CloseSending();
  EXPECT_TRUE(stream->Finish().ok());
  for (auto& s : subs) s->Cancel();
  for (auto& s : subs) s->Wait();
}

TEST(Abuse, ClientTextCannotForgeLogLines) {
  EXPECT_EQ(server::EscapeControlCharacters("room\n[daemon] [error] forged\x1b[2J\\"),
            "room\\x0a[daemon] [error] forged\\x1b[2J\\\\");
  std::ostringstream out;
  auto sink =
      std::make_shared<server::EscapingSink>(std::make_shared<spdlog::sinks::ostream_sink_mt>(out));
  spdlog::logger log("escaping-test", sink);
  log.set_pattern("%v");
  log.info("opened (room '{}')", "a\r\nb\x1b]0;title\x07");
  EXPECT_EQ(out.str(), "opened (room 'a\\x0d\\x0ab\\x1b]0;title\\x07')\n");
}

TEST(Abuse, UdpSenderThatRestartsItsSequenceRecovers) {
  server::AntiReplayWindow w;
  for (uint64_t s = 1; s <= 2003; ++s)
    ASSERT_EQ(w.CheckAndUpdate(s), server::AntiReplayWindow::Verdict::kAccept);
  int dropped = 0;
  uint64_t accepted_from = 0;
  for (uint64_t s = 1; s <= 60; ++s) {
    if (w.CheckAndUpdate(s) == server::AntiReplayWindow::Verdict::kAccept) {
      if (!accepted_from) accepted_from = s;
    } else {
      ++dropped;
    }
  }
  EXPECT_EQ(accepted_from, static_cast<uint64_t>(server::AntiReplayWindow::kRestartAfter));
  EXPECT_EQ(dropped, server::AntiReplayWindow::kRestartAfter - 1);
  // The new window still refuses replays and what is too old for it.
  EXPECT_EQ(w.CheckAndUpdate(45), server::AntiReplayWindow::Verdict::kReplay);
  // Old numbers out of order (a replay of captured datagrams, shuffled) never reset it.
  server::AntiReplayWindow v;
  for (uint64_t s = 1; s <= 2000; ++s) v.CheckAndUpdate(s);
  for (int k = 0; k < 200; ++k)
    EXPECT_EQ(v.CheckAndUpdate(k % 2 ? 100 + k : 1000 - k),
              server::AntiReplayWindow::Verdict::kTooOld);
}

TEST(Abuse, AnUntrackedDeviceIsNotTrackedWhateverItsPose) {
  server::TrackerSample s;
  s.sequence = 1;
  s.sample_time_ns = 1;
  for (auto& dev : s.devices) dev.orientation = Eigen::Quaterniond::Identity();
  s.devices[1].tracked = false;
  s.devices[1].orientation = Eigen::Quaterniond(0, 0, 0, 0);
  s.devices[1].position.setZero();
  EXPECT_FALSE(server::ValidateSample(s, nullptr, {}).has_value());
  s.devices[1].tracked = true;  // a tracked device must have a real rotation
  EXPECT_EQ(server::ValidateSample(s, nullptr, {}), server::DropReason::kBadQuaternion);
}

TEST(Abuse, RecordingsReachTheDiskWithinTheFlushInterval) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("fp-abuse-rec-" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  server::IngressRecorder rec(dir.string());
  const auto clip = WalkClip(10);
  for (size_t k = 0; k < 5; ++k) ASSERT_TRUE(rec.Record("s", Frame(clip, k, "s"), k));
  std::this_thread::sleep_for(
      std::chrono::nanoseconds(server::IngressRecorder::kFlushIntervalNs + 20'000'000));
  rec.WriteDue();
  // Read while the recording is still open (as after kill -9): every record is there.
  EXPECT_EQ(server::ReadIngressRecording((dir / "s.fprec").string()).size(), 5u);
  rec.Close("s");
  std::filesystem::remove_all(dir);
}

TEST(Abuse, PoseGapsOfSessionsStillSendingAreSeen) {
  server::PoseGapMonitor m;
  const uint64_t s = 1'000'000'000;
  m.SampleAccepted("a", 1 * s);
  m.PosePublished("a", 1 * s);
  EXPECT_EQ(m.LongestGapNs(2 * s, s), 0u);
  m.SampleAccepted("a", 2 * s);  // then no pose, while samples keep coming
  m.SampleAccepted("a", 4 * s);
  EXPECT_EQ(m.LongestGapNs(4 * s, s), 2 * s);
  EXPECT_EQ(m.LongestGapNs(6 * s, s), 0u);  // it stopped sending: idle, not starved
  m.Forget("a");
  EXPECT_EQ(m.LongestGapNs(4 * s, s), 0u);
}

}  // namespace
}  // namespace fisherposer
