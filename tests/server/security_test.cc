// The findings of probing the daemon as an attacker and a faulty client would (issue 10),
// each as a test that failed before its fix: the 2^64 timestamp hang, session ownership,
// replayed datagrams keeping sessions alive, recordings of rejected frames, unbounded
// subscriptions, the DNS-rebinding Origin check, health that could not fail, EMFILE.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <limits>
#include <thread>
#include <vector>

#include "client/lib/tracking_client.h"
#include "client/lib/udp_tracker_sender.h"
#include "server/edge/http/http_endpoint.h"
#include "server/edge/recording/ingress_recording.h"
#include "server/tracking_core.h"
#include "tests/support/http_get.h"
#include "tests/support/test_daemon.h"
#include "tests/support/wait_for.h"
#include "tests/support/walk_frames.h"

namespace fisherposer {
namespace {

using client::SessionTicket;
using client::TrackingClient;
using testing::Drops;
using testing::Frame;
using testing::HttpGet;
using testing::StartTestDaemon;
using testing::TestDaemonConfig;
using testing::WaitFor;
using testing::WalkClip;

constexpr uint64_t kMax = std::numeric_limits<uint64_t>::max();

// The status code of the answer to a raw request, reading only its head (a WebSocket that
// was accepted stays open).
std::string StatusOf(int port, const std::string& raw) {
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket s(io);
  s.connect({boost::asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(port)});
  boost::asio::write(s, boost::asio::buffer(raw));
  std::string out;
  boost::system::error_code ec;
  char buf[512];
  while (out.size() < 12 && !ec) out.append(buf, s.read_some(boost::asio::buffer(buf), ec));
  return out.size() >= 12 ? out.substr(9, 3) : "";
}

TEST(Security, ATimestampNearTwoToThe64IsDroppedAndTheDaemonStaysResponsive) {
  auto d = StartTestDaemon(TestDaemonConfig());
  TrackingClient c(testing::LocalClient(*d));
  SessionTicket t, other;
  ASSERT_TRUE(c.Open("", 1.7f, &t).ok());
  ASSERT_TRUE(c.Open("", 1.7f, &other).ok());
  const auto clip = WalkClip(40);
  // Over UDP: the first sample of the session at 2^64 - 1 ms, then at 2^64 - 1.
  client::UdpTrackerSender udp("127.0.0.1", static_cast<uint16_t>(t.udp_port), t);
  for (uint64_t k = 0; k < 2; ++k) {
    auto f = Frame(clip, k, t.id);
    f.set_sample_time_ns(k == 0 ? kMax - 1'000'000 : kMax);
    ASSERT_TRUE(udp.Send(f));
  }
  // Over gRPC, on the other session.
  std::atomic<size_t> poses{0};
  auto stream = c.Stream(other, [&](const v1::PoseFrame&) { ++poses; });
  auto huge = Frame(clip, 0, other.id);
  huge.set_sample_time_ns(kMax);
  ASSERT_TRUE(stream->Send(huge));
  ASSERT_TRUE(WaitFor([&] { return Drops(*d, "bad_time") == 3; })) << Drops(*d, "bad_time");
  // Ingest still works for both paths: valid frames after the bad ones are solved.
  for (size_t k = 1; k < 40; ++k) ASSERT_TRUE(stream->Send(Frame(clip, k, other.id)));
  ASSERT_TRUE(WaitFor([&] { return poses >= 39; }));
  for (size_t k = 2; k < 40; ++k) ASSERT_TRUE(udp.Send(Frame(clip, k, t.id)));
  ASSERT_TRUE(WaitFor(
      [&] { return d->metrics().CounterValue("fisherposer_samples_accepted_total") >= 39 + 38; }));
  EXPECT_TRUE(d->healthy());
  stream->CloseSending();
  stream->Finish();
  // SIGTERM's path, Shutdown, ends within 2 s.
  const auto start = std::chrono::steady_clock::now();
  d->Shutdown();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
}

TEST(Security, AnotherSessionsIdWithoutItsTokenIsRefusedAndTouchesNothing) {
  auto d = StartTestDaemon(TestDaemonConfig());
  TrackingClient c(testing::LocalClient(*d));
  SessionTicket victim, attacker;
  ASSERT_TRUE(c.Open("room", 1.7f, &victim).ok());
  ASSERT_TRUE(c.Open("room", 1.7f, &attacker).ok());
  EXPECT_NE(victim.token, SessionTicket{}.token);  // the response carried a token
  EXPECT_NE(victim.token, attacker.token);
  const auto clip = WalkClip(10);
  // Streaming into the victim's session with the attacker's token, or with none.
  SessionTicket forged = victim;
  forged.token = attacker.token;
  auto s1 = c.Stream(forged, nullptr);
  s1->Send(Frame(clip, 0, victim.id));
  EXPECT_EQ(s1->Finish().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  forged.token = {};
  auto s2 = c.Stream(forged, nullptr);
  s2->Send(Frame(clip, 0, victim.id));
  EXPECT_EQ(s2->Finish().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(d->metrics().CounterValue("fisherposer_samples_received_total"), 0u);
  // Closing it, or reading its poses by id.
  EXPECT_EQ(c.Close(forged).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  auto sub = c.Subscribe({victim.id}, "", nullptr, {attacker});
  EXPECT_EQ(sub->Wait().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(d->core().session_count(), 2u);
  // The owner can do all three.
  auto mine = c.Subscribe({victim.id}, "", nullptr, {victim});
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 1; }));
  std::atomic<size_t> poses{0};
  auto s3 = c.Stream(victim, [&](const v1::PoseFrame&) { ++poses; });
  for (size_t k = 0; k < 10; ++k) ASSERT_TRUE(s3->Send(Frame(clip, k, victim.id)));
  ASSERT_TRUE(WaitFor([&] { return poses >= 10; }));
  s3->CloseSending();
  EXPECT_TRUE(s3->Finish().ok());
  EXPECT_TRUE(c.Close(victim).ok());
  mine->Cancel();
  mine->Wait();
}

TEST(Security, RoomScopedBearerTokens) {
  auto cfg = TestDaemonConfig();
  cfg.auth_tokens = {"admin", "guest@lobby|stage"};
  auto d = StartTestDaemon(cfg);
  TrackingClient admin(testing::LocalClient(*d, "admin")), guest(testing::LocalClient(*d, "guest"));
  SessionTicket in_lobby, in_vip, t;
  ASSERT_TRUE(admin.Open("vip", 1.7f, &in_vip).ok());
  ASSERT_TRUE(guest.Open("lobby", 1.7f, &in_lobby).ok());
  EXPECT_EQ(guest.Open("vip", 1.7f, &t).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  auto vip_room = guest.Subscribe({}, "vip", nullptr);
  EXPECT_EQ(vip_room->Wait().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  auto vip_id = guest.Subscribe({in_vip.id}, "", nullptr);
  EXPECT_EQ(vip_id->Wait().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  // A bearer token allowed for the room may watch its sessions by id without their tokens.
  auto lobby_id = guest.Subscribe({in_lobby.id}, "", nullptr);
  auto admin_vip = admin.Subscribe({in_vip.id}, "", nullptr);
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 2; }));
  lobby_id->Cancel();
  admin_vip->Cancel();
  EXPECT_EQ(lobby_id->Wait().error_code(), grpc::StatusCode::CANCELLED);
  // The viewer: scoped tokens need a room they are allowed for.
  const int port = d->metrics_port();
  const auto upgrade = [&](const std::string& query) {
    return StatusOf(port, "GET /viewer/ws" + query +
                              " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: Upgrade\r\n"
                              "Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
                              "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n");
  };
  EXPECT_EQ(upgrade("?token=guest"), "403");
  EXPECT_EQ(upgrade("?token=guest&room=vip"), "403");
  EXPECT_EQ(upgrade("?token=nobody&room=lobby"), "401");
  server::DaemonConfig bad = TestDaemonConfig();
  bad.auth_tokens = {"t@"};
  EXPECT_THROW(bad.Validate(), server::ConfigError);
}

TEST(Security, AReplayedDatagramDoesNotKeepASessionAlive) {
  auto cfg = TestDaemonConfig();
  cfg.sessions_idle_timeout_s = 0.6;
  auto d = StartTestDaemon(cfg);
  TrackingClient c(testing::LocalClient(*d));
  SessionTicket t;
  ASSERT_TRUE(c.Open("", 1.7f, &t).ok());
  client::UdpTrackerSender udp("127.0.0.1", static_cast<uint16_t>(t.udp_port), t);
  const auto clip = WalkClip(5);
  const std::string datagram = udp.Encode(Frame(clip, 0, t.id));
  udp.SendRaw(datagram);
  ASSERT_TRUE(WaitFor(
      [&] { return d->metrics().CounterValue("fisherposer_samples_received_total") == 1; }));
  // An attacker who captured it replays it every 100 ms: the session is reaped anyway.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  while (d->core().session_count() > 0 && std::chrono::steady_clock::now() < deadline) {
    udp.SendRaw(datagram);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(d->core().session_count(), 0u);
  EXPECT_GE(Drops(*d, "udp_replay"), 3u);
}

TEST(Security, RecordingKeepsOnlyValidatedFramesWithinItsBudget) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("fp-security-rec-" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  auto cfg = TestDaemonConfig();
  cfg.recording_dir = dir.string();
  auto d = StartTestDaemon(cfg);
  TrackingClient c(testing::LocalClient(*d));
  SessionTicket t;
  ASSERT_TRUE(c.Open("", 1.7f, &t).ok());
  const auto clip = WalkClip(20);
  auto stream = c.Stream(t, nullptr);
  for (size_t k = 0; k < 10; ++k) ASSERT_TRUE(stream->Send(Frame(clip, k, t.id)));
  auto nan = Frame(clip, 10, t.id);
  nan.mutable_head()->mutable_pose()->mutable_position()->set_x(std::nanf(""));
  ASSERT_TRUE(stream->Send(nan));
  auto huge = Frame(clip, 10, t.id);
  huge.set_sample_time_ns(kMax);
  ASSERT_TRUE(stream->Send(huge));
  ASSERT_TRUE(WaitFor(
      [&] { return d->metrics().CounterValue("fisherposer_samples_received_total") == 12; }));
  stream->CloseSending();
  stream->Finish();
  ASSERT_TRUE(c.Close(t).ok());
  const auto frames = server::ReadIngressRecording((dir / (t.id + ".fprec")).string());
  EXPECT_EQ(frames.size(), 10u);  // not the NaN frame, not the 2^64 one
  // The budget: a recorder of 200 bytes keeps what fits and counts the rest.
  server::MetricsRegistry m;
  server::IngressRecorder small((dir / "small").string(), 200, &m);
  int recorded = 0;
  for (size_t k = 0; k < 10; ++k) recorded += small.Record("s", Frame(clip, k, "s"), k);
  EXPECT_GT(recorded, 0);
  EXPECT_LT(recorded, 10);
  EXPECT_EQ(m.CounterValue("fisherposer_recording_frames_dropped_total", "reason=\"budget\""),
            static_cast<uint64_t>(10 - recorded));
  std::filesystem::remove_all(dir);
}

TEST(Security, SubscriptionsAreBounded) {
  auto cfg = TestDaemonConfig();
  cfg.subscribers_max_per_connection = 3;
  cfg.subscribers_max_filter_ids = 4;
  cfg.sessions_max_per_client = 5;
  auto d = StartTestDaemon(cfg);
  TrackingClient c(testing::LocalClient(*d));
  std::vector<std::unique_ptr<client::Subscription>> subs;
  for (int k = 0; k < 3; ++k) subs.push_back(c.Subscribe({}, "r" + std::to_string(k), nullptr));
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 3; }));
  auto fourth = c.Subscribe({}, "r4", nullptr);
  EXPECT_EQ(fourth->Wait().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  std::vector<std::string> many(5, "0123456789abcdef");
  auto big = c.Subscribe(many, "", nullptr);
  EXPECT_EQ(big->Wait().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // Cancelled subscriptions free their slots.
  for (auto& s : subs) {
    s->Cancel();
    s->Wait();
  }
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 0; }));
  auto again = c.Subscribe({}, "r0", nullptr);
  ASSERT_TRUE(WaitFor([&] { return d->core().hub().size() == 1; }));
  again->Cancel();
  again->Wait();
  // Sessions per client address.
  SessionTicket t;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(c.Open("", 1.7f, &t).ok());
  EXPECT_EQ(c.Open("", 1.7f, &t).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_GT(d->metrics().CounterValue("fisherposer_refused_total",
                                      "limit=\"subscribers.max_per_connection\""),
            0u);
}

TEST(Security, StatusMessagesDoNotEchoLongClientStrings) {
  auto d = StartTestDaemon(TestDaemonConfig());
  TrackingClient c(testing::LocalClient(*d));
  const std::string id(10'000, 'A');
  SessionTicket t;
  t.id = id;
  EXPECT_EQ(c.Close(t).error_message().size() < 200, true);
  // A real session's token (a stream whose token opens nothing is refused before its first
  // frame), and the long id in the frame.
  SessionTicket real;
  ASSERT_TRUE(c.Open("", 1.7f, &real).ok());
  t.token = real.token;
  auto s = c.Stream(t, nullptr);
  s->Send(Frame(WalkClip(2), 0, id));
  const auto status = s->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_LT(status.error_message().size(), 200u);
}

TEST(Security, ViewerOriginMustBeTheDaemonsAddressOrListed) {
  EXPECT_TRUE(server::HostIsAddress("127.0.0.1:9464"));
  EXPECT_TRUE(server::HostIsAddress("[::1]:9464"));
  EXPECT_TRUE(server::HostIsAddress("localhost:80"));
  EXPECT_FALSE(server::HostIsAddress("evil.example:9464"));
  auto d = StartTestDaemon(TestDaemonConfig());
  const auto upgrade = [&](const std::string& host, const std::string& origin) {
    return StatusOf(d->metrics_port(), "GET /viewer/ws HTTP/1.1\r\nHost: " + host +
                                           "\r\nOrigin: " + origin +
                                           "\r\nConnection: Upgrade\r\nUpgrade: websocket\r\n"
                                           "Sec-WebSocket-Version: 13\r\n"
                                           "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n");
  };
  // DNS rebinding: the attacker's name resolves here, so Host and Origin agree.
  EXPECT_EQ(upgrade("evil.example:9464", "http://evil.example:9464"), "421");  // unknown Host
  const std::string own_port = std::to_string(d->metrics_port());
  EXPECT_EQ(upgrade("127.0.0.1:" + own_port, "http://evil.example:9464"), "403");
  const std::string own = "127.0.0.1:" + std::to_string(d->metrics_port());
  EXPECT_EQ(upgrade(own, "http://" + own), "101");
}

TEST(Security, HealthFailsWhileAThreadIsStuck) {
  auto cfg = TestDaemonConfig();
  cfg.health_stall_timeout_s = 0.3;
  auto d = StartTestDaemon(cfg);
  TrackingClient c(testing::LocalClient(*d));
  EXPECT_EQ(c.Health(), "SERVING");
  std::atomic<bool> release{false};
  std::thread stuck([&] {
    server::StallMonitor::Busy busy(&d->stall_monitor(), "worker");
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  });
  ASSERT_TRUE(WaitFor([&] { return c.Health() == "NOT_SERVING"; }));
  EXPECT_NE(HttpGet(d->metrics_port(), "/healthz").find("503"), std::string::npos);
  release = true;
  stuck.join();
  ASSERT_TRUE(WaitFor([&] { return c.Health() == "SERVING"; }));
  EXPECT_NE(HttpGet(d->metrics_port(), "/healthz").find("200 OK"), std::string::npos);
}

TEST(Security, HttpAcceptBacksOffOnEmfileAndRecovers) {
  server::MetricsRegistry m;
  server::HttpEndpointOptions o;
  o.metrics_text = [] { return std::string("ok\n"); };
  o.ready = [] { return true; };
  o.metrics = &m;
  server::HttpEndpoint http(o);
  // Use up this process's descriptors, so that the endpoint's accept fails with EMFILE.
  rlimit old{};
  getrlimit(RLIMIT_NOFILE, &old);
  rlimit low = old;
  low.rlim_cur = 256;
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &low), 0);
  boost::asio::io_context io;  // the client's own descriptors first
  boost::asio::ip::tcp::socket s(io);
  s.open(boost::asio::ip::tcp::v4());
  std::vector<int> fds;
  for (int fd; (fd = open("/dev/null", O_RDONLY)) >= 0;) fds.push_back(fd);
  ASSERT_FALSE(fds.empty());
  s.connect({boost::asio::ip::make_address("127.0.0.1"), http.port()});
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const uint64_t errors = m.CounterValue("fisherposer_http_accept_errors_total");
  for (int fd : fds) close(fd);
  setrlimit(RLIMIT_NOFILE, &old);
  EXPECT_GE(errors, 1u);
  EXPECT_LT(errors, 20u);  // backed off: a spinning accept makes thousands a second
  // Descriptors are free again: the pending connection and new ones are served.
  boost::asio::write(
      s, boost::asio::buffer(
             std::string("GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")));
  std::string out;
  boost::system::error_code ec;
  char buf[512];
  for (;;) {
    const size_t n = s.read_some(boost::asio::buffer(buf), ec);
    out.append(buf, n);
    if (ec) break;
  }
  EXPECT_NE(out.find("200 OK"), std::string::npos);
  EXPECT_NE(HttpGet(http.port(), "/metrics").find("200 OK"), std::string::npos);
}

TEST(Security, ConfigRejectsNegativeNanAndHugeValues) {
  for (const auto& [key, value] :
       std::vector<std::pair<std::string, std::string>>{{"sessions.idle_timeout_s", "-1"},
                                                        {"sessions.idle_timeout_s", "nan"},
                                                        {"sessions.max_time_leap_s", "inf"},
                                                        {"sessions.rate_limit_hz", "-5"},
                                                        {"subscribers.queue", "4294967296"},
                                                        {"batch.max_queue", "99999999999"},
                                                        {"grpc.max_message_bytes", "3000000000"},
                                                        {"recording.max_bytes", "-1"},
                                                        {"health.stall_timeout_s", "0"}}) {
    server::DaemonConfig c;
    c.Set(key, value);
    EXPECT_THROW(c.Validate(), server::ConfigError) << key << "=" << value;
  }
  server::DaemonConfig defaults;
  EXPECT_NO_THROW(defaults.Validate());
  EXPECT_EQ(defaults.grpc_listen.rfind("127.0.0.1:", 0), 0u);  // loopback unless configured
}

}  // namespace
}  // namespace fisherposer
