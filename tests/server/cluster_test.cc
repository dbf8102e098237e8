// Rooms across daemons with a real nats-server: three daemons on loopback (one a separate
// `fisherposer serve` process, so that it can be SIGKILLed), sessions on two of them, a room
// subscriber on the third. Every session of the room arrives there, each pose once and in
// order; the directory lists them; closing, a NATS restart and the death of a daemon end
// in the right end markers while local serving goes on.
#include <gtest/gtest.h>

#include <map>
#include <mutex>
#include <set>

#include "server/cluster/cluster_node.h"
#include "tests/support/child_process.h"
#include "tests/support/nats_server.h"
#include "tests/support/test_daemon.h"
#include "tests/support/wait_for.h"
#include "tests/support/walk_frames.h"

namespace fisherposer {
namespace {

using client::SessionTicket;
using client::TrackingClient;
using testing::Frame;
using testing::WaitFor;

server::DaemonConfig ClusterConfig(const std::string& nats_url, const std::string& id) {
  auto c = testing::TestDaemonConfig();
  c.udp_enabled = false;
  c.cluster.nats_url = nats_url;
  c.cluster.daemon_id = id;
  c.cluster.heartbeat_s = 0.2;
  c.cluster.directory_ttl_s = 1.0;
  return c;
}

// The value of one unlabelled gauge of a daemon's /metrics text (-1 when absent).
double Gauge(server::Daemon& d, const std::string& name) {
  const std::string text = d.metrics().RenderText();
  const auto at = text.find("\n" + name + " ");
  return at == std::string::npos ? -1 : std::stod(text.substr(at + name.size() + 2));
}

// What a room subscriber saw, per session.
struct RoomWatch {
  std::mutex mu;
  std::map<std::string, std::vector<uint64_t>> frames;  // model_frame, in arrival order
  std::map<std::string, int> ends;
  size_t Count(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu);
    return frames[id].size();
  }
  int Ends(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu);
    return ends[id];
  }
};

// A session streaming walk frames from its own thread-free loop (Send per call).
struct Streamer {
  Streamer(TrackingClient& c, const std::string& room) : client(c) {
    const auto s = c.Open(room, 1.75f, &ticket);
    if (!s.ok()) throw std::runtime_error("open: " + s.error_message());
    stream = c.Stream(ticket, [this](const v1::PoseFrame&) { ++own_poses; });
  }
  // Frame k of an endless walk (the clip again and again on one timeline).
  void Send(size_t n) {
    const size_t len = clip.samples.size();
    for (size_t i = 0; i < n; ++i, ++k)
      stream->Send(Frame(clip, k % len, ticket.id, 1'000'000'000 + (k / len) * len * 16'666'667));
  }
  TrackingClient& client;
  SessionTicket ticket;
  std::unique_ptr<client::TrackerStream> stream;
  std::atomic<size_t> own_poses{0};
  client::ReplayClip clip = testing::WalkClip(240);
  size_t k = 0;
};

TEST(Cluster, ARoomSpansDaemonsThroughNatsRestartsAndADaemonsDeath) {
  testing::NatsServer nats("cluster-test");

  // Daemon A: a separate process.
  const auto log_a = std::filesystem::temp_directory_path() /
                     ("fp-cluster-a-" + std::to_string(getpid()) + ".log");
  testing::ChildProcess a(
      {FISHERPOSER_BIN, "serve",
       "--set",         "grpc.listen=127.0.0.1:0",
       "--set",         "udp.enabled=false",
       "--set",         "metrics.enabled=false",
       "--set",         "model.path=" + testing::WriteSmallCheckpoint("small.fpck"),
       "--set",         "model.threads=1",
       "--set",         "sessions.rate_limit_hz=0",
       "--set",         "sessions.max_pending_frames=100000",
       "--set",         "cluster.nats_url=" + nats.url(),
       "--set",         "cluster.daemon_id=daemon-a",
       "--set",         "cluster.heartbeat_s=0.2",
       "--set",         "cluster.directory_ttl_s=1"},
      log_a.string());
  const auto port_a = a.WaitForLog(R"(gRPC on port (\d+))");
  ASSERT_TRUE(port_a) << a.Log();
  ASSERT_TRUE(a.WaitForLog("serving:")) << a.Log();
  client::ClientOptions oa;
  oa.target = "127.0.0.1:" + *port_a;
  TrackingClient ca(oa);

  auto b = testing::StartTestDaemon(ClusterConfig(nats.url(), "daemon-b"));
  auto c = testing::StartTestDaemon(ClusterConfig(nats.url(), "daemon-c"));
  TrackingClient cb(testing::LocalClient(*b)), cc(testing::LocalClient(*c));
  // A unary call fails at once when its channel's first connection attempt fails, which on a
  // loaded box happened once in 53 runs (2026-12-19): connect first, then open.
  for (auto* client : {&ca, &cb, &cc}) ASSERT_TRUE(client->WaitForConnected(15000)) << a.Log();

  Streamer a1(ca, "arena"), a2(ca, "arena"), b1(cb, "arena"), b_other(cb, "other");

  RoomWatch watch;
  auto sub = cc.Subscribe(
      {}, "arena",
      [&](const v1::PoseFrame& f) {
        std::lock_guard<std::mutex> lock(watch.mu);
        watch.frames[f.session_id()].push_back(f.model_frame());
      },
      {},
      [&](const std::string& id) {
        std::lock_guard<std::mutex> lock(watch.mu);
        ++watch.ends[id];
      });
  // The subscription reaches NATS asynchronously; wait until C has it, then until the
  // directory knows every session.
  ASSERT_TRUE(WaitFor([&] { return Gauge(*c, "fisherposer_cluster_subscriptions") == 1; }));
  ASSERT_TRUE(WaitFor([&] {
    v1::ListSessionsResponse r;
    return cc.ListSessions("", &r).ok() && r.sessions_size() == 4;
  }));

  for (auto* s : {&a1, &a2, &b1, &b_other}) s->Send(90);
  for (auto* s : {&a1, &a2, &b1})
    EXPECT_TRUE(WaitFor([&] { return watch.Count(s->ticket.id) >= 90; }, 20000))
        << s->ticket.id << ": " << watch.Count(s->ticket.id);
  EXPECT_EQ(watch.Count(b_other.ticket.id), 0u);  // another room

  // The directory, from C: sessions of A and B with their daemons; by room.
  v1::ListSessionsResponse listed;
  ASSERT_TRUE(cc.ListSessions("arena", &listed).ok());
  EXPECT_TRUE(listed.cluster());
  EXPECT_EQ(listed.daemon_id(), "daemon-c");
  std::map<std::string, std::string> daemon_of;
  for (const auto& s : listed.sessions()) daemon_of[s.session_id()] = s.daemon_id();
  EXPECT_EQ(daemon_of.size(), 3u);
  EXPECT_EQ(daemon_of[a1.ticket.id], "daemon-a");
  EXPECT_EQ(daemon_of[b1.ticket.id], "daemon-b");

  // A remote session by id: its token is needed on C too.
  auto denied = cc.Subscribe({a1.ticket.id}, "", nullptr);
  EXPECT_EQ(denied->Wait().error_code(), grpc::StatusCode::PERMISSION_DENIED);
  std::atomic<size_t> by_id{0};
  auto owned =
      cc.Subscribe({a1.ticket.id}, "", [&](const v1::PoseFrame&) { ++by_id; }, {a1.ticket});
  ASSERT_TRUE(WaitFor([&] { return Gauge(*c, "fisherposer_cluster_subscriptions") == 2; }));
  a1.Send(30);
  EXPECT_TRUE(WaitFor([&] { return by_id >= 30; })) << by_id;
  owned->Cancel();

  // Closing a session on B: one end marker on C (not a second one from the directory).
  ASSERT_TRUE(b1.client.Close(b1.ticket).ok());
  EXPECT_TRUE(WaitFor([&] { return watch.Ends(b1.ticket.id) >= 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(watch.Ends(b1.ticket.id), 1);
  // It came over the bus from B, not from the directory noticing the session gone.
  EXPECT_EQ(c->metrics().CounterValue("fisherposer_cluster_remote_sessions_ended_total"), 0u);

  // NATS dies: every daemon keeps serving its own sessions; after the restart the room flows
  // again (reconnected and resubscribed).
  nats.Kill();
  const size_t own_before = b_other.own_poses;
  b_other.Send(30);
  EXPECT_TRUE(WaitFor([&] { return b_other.own_poses >= own_before + 30; }));
  nats.Start();
  ASSERT_TRUE(WaitFor(
      [&] {
        return Gauge(*c, "fisherposer_cluster_connected") == 1 &&
               Gauge(*b, "fisherposer_cluster_connected") == 1;
      },
      15000));
  // A reconnects too; its poses reach C again.
  const size_t a2_before = watch.Count(a2.ticket.id);
  EXPECT_TRUE(WaitFor(
      [&] {
        a2.Send(1);
        std::this_thread::sleep_for(std::chrono::milliseconds(8));
        return watch.Count(a2.ticket.id) >= a2_before + 30;
      },
      20000))
      << watch.Count(a2.ticket.id) - a2_before;

  // Every session's frames arrived once each, in order, through all of it.
  {
    std::lock_guard<std::mutex> lock(watch.mu);
    for (const auto& [id, frames] : watch.frames)
      for (size_t i = 1; i < frames.size(); ++i)
        ASSERT_LT(frames[i - 1], frames[i]) << id << " at " << i;
  }

  // A dies without a word: within the TTL (+ a heartbeat) its sessions end on C.
  a.Kill(SIGKILL);
  EXPECT_TRUE(WaitFor(
      [&] { return watch.Ends(a1.ticket.id) == 1 && watch.Ends(a2.ticket.id) == 1; }, 5000));
  EXPECT_EQ(c->metrics().CounterValue("fisherposer_cluster_remote_sessions_ended_total"), 2u);
  v1::ListSessionsResponse after;
  ASSERT_TRUE(cc.ListSessions("", &after).ok());
  ASSERT_EQ(after.sessions_size(), 1);
  EXPECT_EQ(after.sessions(0).session_id(), b_other.ticket.id);
  EXPECT_EQ(watch.Ends(b_other.ticket.id), 0);

  sub->Cancel();
  for (auto* s : {&b_other}) {
    s->stream->CloseSending();
    s->stream->Finish();
  }
  EXPECT_EQ(c->metrics().CounterValue("fisherposer_cluster_malformed_total"), 0u);
}

TEST(Cluster, ADaemonStartsAndServesWhileNatsIsDownThenJoins) {
  testing::NatsServer nats("cluster-late");
  const std::string url = nats.url();
  nats.Kill();
  auto b = testing::StartTestDaemon(ClusterConfig(url, "daemon-b"));  // does not wait for NATS
  TrackingClient cb(testing::LocalClient(*b));
  Streamer s(cb, "arena");
  s.Send(30);
  EXPECT_TRUE(WaitFor([&] { return s.own_poses >= 30; }));
  EXPECT_GT(b->metrics().CounterValue("fisherposer_cluster_published_total") +
                b->metrics().CounterValue("fisherposer_cluster_unpublished_total"),
            0u);
  nats.Start();
  auto c = testing::StartTestDaemon(ClusterConfig(url, "daemon-c"));
  TrackingClient cc(testing::LocalClient(*c));
  EXPECT_TRUE(WaitFor(
      [&] {
        v1::ListSessionsResponse r;
        return cc.ListSessions("arena", &r).ok() && r.sessions_size() == 1 &&
               r.sessions(0).daemon_id() == "daemon-b";
      },
      15000));
  // A graceful stop of B: its session ends on C at once (no TTL wait).
  std::atomic<int> ended{0};
  auto sub = cc.Subscribe({}, "arena", nullptr, {}, [&](const std::string&) { ++ended; });
  ASSERT_TRUE(WaitFor([&] { return Gauge(*c, "fisherposer_cluster_subscriptions") == 1; }));
  s.stream->CloseSending();
  s.stream->Finish();
  b->Shutdown();
  EXPECT_TRUE(WaitFor([&] { return ended == 1; }, 900)) << ended;
  sub->Cancel();
}

TEST(Cluster, JoinsOverTlsWithATokenAndStaysOutWithAWrongOne) {
  const std::string certs = std::string(FISHERPOSER_SOURCE_DIR) + "/tests/data/certs/";
  testing::NatsServer nats("cluster-tls", {"--auth", "s3cret", "--tls", "--tlscert",
                                           certs + "server.pem", "--tlskey", certs + "server.key"});
  const std::string url = "tls://127.0.0.1:" + std::to_string(nats.port());
  auto good = ClusterConfig(url, "daemon-good");
  good.cluster.token = "s3cret";
  good.cluster.tls_ca = certs + "ca.pem";
  auto bad = good;
  bad.cluster.daemon_id = "daemon-bad";
  bad.cluster.token = "wrong";
  auto g = testing::StartTestDaemon(good);
  auto b = testing::StartTestDaemon(bad);  // serves anyway, retrying NATS in the background
  EXPECT_TRUE(WaitFor([&] { return Gauge(*g, "fisherposer_cluster_connected") == 1; }, 5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  EXPECT_EQ(Gauge(*b, "fisherposer_cluster_connected"), 0);
  EXPECT_TRUE(b->healthy());
  // The good one's directory never hears of the bad one.
  TrackingClient cb(testing::LocalClient(*b));
  SessionTicket t;
  ASSERT_TRUE(cb.Open("arena", 1.75f, &t).ok());
  TrackingClient cg(testing::LocalClient(*g));
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  v1::ListSessionsResponse r;
  ASSERT_TRUE(cg.ListSessions("", &r).ok());
  EXPECT_EQ(r.sessions_size(), 0);
}

TEST(Cluster, ASubscriberLeavingWhileNatsIsDownFreesItsSubscriptionAtOnce) {
  testing::NatsServer nats("cluster-down");
  auto c = testing::StartTestDaemon(ClusterConfig(nats.url(), "daemon-c"));
  TrackingClient cc(testing::LocalClient(*c));
  auto sub = cc.Subscribe({}, "arena", nullptr);
  ASSERT_TRUE(WaitFor([&] { return Gauge(*c, "fisherposer_cluster_subscriptions") == 1; }));
  nats.Kill();
  ASSERT_TRUE(WaitFor([&] { return Gauge(*c, "fisherposer_cluster_connected") == 0; }, 5000));
  const auto start = std::chrono::steady_clock::now();
  sub->Cancel();
  sub->Wait();
  EXPECT_TRUE(WaitFor([&] { return Gauge(*c, "fisherposer_cluster_subscriptions") == 0; }, 3000));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
  c->Shutdown();  // and the daemon still stops promptly with NATS gone
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

}  // namespace
}  // namespace fisherposer
