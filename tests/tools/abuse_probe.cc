// abuse-probe: attacks a running daemon from outside, as issue 37's findings did, while one
// headset session of its own streams, and prints what a user and an orchestrator would see:
// the daemon's RSS growth, the headset's longest pose gap, the slowest /healthz answer.
//   abuse-probe --grpc-port P --metrics-port M --pid PID [--seconds S]
// Phases (each bounded, S seconds at most): rapid reset (20 000 stream open/cancel pairs per
// connection, new connections until S, from 200 attacker addresses 127.0.1.N in turn), slow
// HTTP (64 unfinished requests held from 127.0.0.9), watcher flood (600 Subscribe calls).
// The probe's own headset and health checks come from 127.0.0.1 and 127.0.0.2. Loopback only. Exits
// non-zero when a goal is missed: RSS +100 MB, a pose gap over 250 ms, a health answer over 2 s.
#include <boost/asio.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "client/lib/tracking_client.h"
#include "tests/support/raw_http2_client.h"
#include "tests/support/walk_frames.h"

namespace fp = fisherposer;
namespace asio = boost::asio;
using Clock = std::chrono::steady_clock;

namespace {

double RssMb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  while (in >> key)
    if (key == "VmRSS:") {
      double kb = 0;
      in >> kb;
      return kb / 1024;
    }
  return 0;
}

// A GET from 127.0.0.2 (a probe's own address): the whole answer as far as it came within
// 3 s, or "" on failure.
std::string GetFrom127002(int port, const std::string& path) {
  const auto start = Clock::now();
  try {
    asio::io_context io;
    asio::ip::tcp::socket s(io);
    s.open(asio::ip::tcp::v4());
    s.bind({asio::ip::make_address("127.0.0.2"), 0});
    s.connect({asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(port)});
    asio::write(s, asio::buffer("GET " + path +
                                " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"));
    std::string out;
    boost::system::error_code ec;
    char buf[4096];
    s.non_blocking(true);
    while (Clock::now() - start < std::chrono::seconds(3)) {
      const size_t n = s.read_some(asio::buffer(buf), ec);
      if (ec == asio::error::would_block) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
      out.append(buf, n);
      if (ec) break;
    }
    return out;
  } catch (const std::exception&) {
    return "";
  }
}

// Seconds a GET /healthz took, or 99 when it got no status (healthy or not) within 3 s.
double HealthSeconds(int port) {
  const auto start = Clock::now();
  const std::string out = GetFrom127002(port, "/healthz");
  if (out.find(" 200 ") == std::string::npos && out.find(" 503 ") == std::string::npos) return 99;
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// One sample of the daemon's /metrics (its name with labels, as printed), or -1.
double Metric(int port, const std::string& sample) {
  const std::string text = GetFrom127002(port, "/metrics");
  const auto at = text.find("\n" + sample + " ");
  return at == std::string::npos ? -1 : std::atof(text.c_str() + at + sample.size() + 2);
}

struct Watch {
  double rss_before = 0, rss_peak = 0, gap_s = 0, health_s = 0;
};

// Runs `attack` while a headset streams at 60 Hz and health is probed every 200 ms.
template <typename Attack>
Watch Observe(int grpc_port, int metrics_port, int pid, double seconds, Attack attack) {
  fp::client::ClientOptions o;
  o.target = "127.0.0.1:" + std::to_string(grpc_port);
  fp::client::TrackingClient c(o);
  fp::client::SessionTicket t;
  if (!c.Open("abuse-probe", 1.7f, &t).ok()) throw std::runtime_error("cannot open a session");
  std::atomic<int64_t> last_pose_ns{0};
  const auto now_ns = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
        .count();
  };
  auto stream = c.Stream(t, [&](const fp::v1::PoseFrame&) { last_pose_ns = now_ns(); });
  // One walk long enough for the whole phase (a clip that starts over would teleport the
  // headset, which the session treats as a new start).
  const int frames = static_cast<int>(60 * (seconds + 10));
  const auto clip = fp::testing::WalkClip(frames);
  Watch w;
  w.rss_before = RssMb(pid);
  std::atomic<bool> done{false};
  std::atomic<double> gap{0}, health{0}, peak{w.rss_before};
  std::thread headset([&] {
    for (size_t k = 0; !done; ++k) {
      stream->Send(fp::testing::Frame(clip, std::min<size_t>(k, frames - 1), t.id));
      std::this_thread::sleep_for(std::chrono::microseconds(16667));
      if (k > 60 && last_pose_ns > 0) gap = std::max<double>(gap, (now_ns() - last_pose_ns) * 1e-9);
    }
  });
  std::thread prober([&] {
    while (!done) {
      health = std::max(health.load(), HealthSeconds(metrics_port));
      peak = std::max(peak.load(), RssMb(pid));
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
  std::this_thread::sleep_for(std::chrono::seconds(2));  // poses flowing first
  gap = 0;
  attack();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  done = true;
  headset.join();
  prober.join();
  stream->CloseSending();
  stream->Finish();
  c.Close(t);
  w.rss_peak = peak;
  w.gap_s = gap;
  w.health_s = health;
  return w;
}

}  // namespace

int main(int argc, char** argv) {
  int grpc_port = 0, metrics_port = 0, pid = 0;
  double seconds = 10;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--grpc-port")
      grpc_port = std::atoi(argv[i + 1]);
    else if (k == "--metrics-port")
      metrics_port = std::atoi(argv[i + 1]);
    else if (k == "--pid")
      pid = std::atoi(argv[i + 1]);
    else if (k == "--seconds")
      seconds = std::atof(argv[i + 1]);
  }
  if (!grpc_port || !metrics_port || !pid) {
    std::fprintf(stderr,
                 "usage: abuse-probe --grpc-port P --metrics-port M --pid PID [--seconds S]\n");
    return 2;
  }
  const auto budget = std::chrono::duration<double>(seconds);
  bool ok = true;
  const auto report = [&](const char* name, const Watch& w, const std::string& detail) {
    const double grew = w.rss_peak - w.rss_before;
    const bool pass = grew < 100 && w.gap_s < 0.25 && w.health_s < 2;
    ok &= pass;
    std::printf(
        "%-12s RSS %+6.1f MB (peak %.0f MB)  longest pose gap %4.0f ms  slowest /healthz "
        "%5.0f ms  %s  %s\n",
        name, grew, w.rss_peak, w.gap_s * 1000, w.health_s * 1000, detail.c_str(),
        pass ? "ok" : "MISSED");
    std::fflush(stdout);
  };
  {
    size_t pairs = 0, connections = 0;
    const auto w = Observe(grpc_port, metrics_port, pid, seconds, [&] {
      const auto end = Clock::now() + budget;
      while (Clock::now() < end) {
        // From attacker addresses of their own (the headset is 127.0.0.1), one after another.
        const std::string source = "127.0.1." + std::to_string(1 + connections % 200);
        const size_t sent = fp::testing::RapidReset(static_cast<uint16_t>(grpc_port), 20000,
                                                    std::chrono::milliseconds(200), source.c_str())
                                .pairs_sent;
        pairs += sent;
        ++connections;
        // At the finding's rate: 10 000 pairs a second, reconnecting when cut off.
        std::this_thread::sleep_for(std::chrono::microseconds(std::max<size_t>(10000, sent * 100)));
      }
    });
    report("rapid-reset", w,
           std::to_string(pairs) + " pairs on " + std::to_string(connections) + " connections");
  }
  {
    size_t held = 0;
    const auto w = Observe(grpc_port, metrics_port, pid, seconds, [&] {
      asio::io_context io;
      std::vector<std::unique_ptr<asio::ip::tcp::socket>> slow;
      const auto end = Clock::now() + budget;
      while (Clock::now() < end) {  // keep 64 unfinished requests open, reconnecting
        slow.erase(std::remove_if(slow.begin(), slow.end(),
                                  [](const auto& s) {
                                    boost::system::error_code ec;
                                    char b[64];
                                    s->non_blocking(true);
                                    s->read_some(asio::buffer(b), ec);
                                    return ec && ec != asio::error::would_block;
                                  }),
                   slow.end());
        while (slow.size() < 64) {
          auto s = std::make_unique<asio::ip::tcp::socket>(io);
          boost::system::error_code ec;
          s->open(asio::ip::tcp::v4(), ec);
          s->bind({asio::ip::make_address("127.0.0.9"), 0}, ec);
          s->connect({asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(metrics_port)},
                     ec);
          if (!ec)
            asio::write(*s, asio::buffer(std::string("GET /metrics HTTP/1.1\r\nHost: 1")), ec);
          slow.push_back(std::move(s));
          ++held;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    });
    report("slow-http", w, std::to_string(held) + " slow connections opened");
  }
  {
    const std::string refusals = "fisherposer_refused_total{limit=\"subscribers.max_per_client\"}";
    const double refused_before = std::max(0.0, Metric(metrics_port, refusals));
    double refused = 0;
    bool headset_ok = false;
    const auto w = Observe(grpc_port, metrics_port, pid, seconds, [&] {
      fp::client::ClientOptions o;
      o.target = "127.0.0.1:" + std::to_string(grpc_port);
      // A connection of its own (not the probe's headset's): another client.
      o.channel_args.push_back({GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1});
      fp::client::TrackingClient c(o);
      std::vector<std::unique_ptr<fp::client::Subscription>> subs;
      for (int k = 0; k < 600; ++k) subs.push_back(c.Subscribe({}, "empty-room", nullptr));
      std::this_thread::sleep_for(std::min(std::chrono::duration<double>(2.0), budget));
      // A headset still gets its Stream with every watcher slot it could take held.
      fp::client::SessionTicket t;
      headset_ok = c.Open("abuse-probe", 1.7f, &t).ok();
      refused = Metric(metrics_port, refusals) - refused_before;
      for (auto& s : subs) s->Cancel();
      for (auto& s : subs) s->Wait();
      c.Close(t);
    });
    report("watchers", w,
           std::to_string(static_cast<int>(refused)) + " of 600 Subscribe calls refused " +
               "(subscribers.max_per_client), a new session " +
               (headset_ok ? "opened" : "REFUSED"));
  }
  return ok ? 0 : 1;
}
