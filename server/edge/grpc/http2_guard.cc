#include "server/edge/grpc/http2_guard.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>

#include "server/edge/grpc/http2_frame_scanner.h"

namespace fisherposer::server {
namespace asio = boost::asio;
using asio::ip::tcp;

namespace {

// Events per second, in bursts of up to twice the rate.
class TokenBucket {
 public:
  explicit TokenBucket(double rate) : rate_(rate), tokens_(2 * rate) {}
  bool Take(std::chrono::steady_clock::time_point now) {
    const double dt = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    tokens_ = std::min(2 * rate_, tokens_ + dt * rate_);
    if (tokens_ < 1) return false;
    tokens_ -= 1;
    return true;
  }

 private:
  double rate_, tokens_;
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

constexpr uint32_t kEnhanceYourCalm = 0xb;
constexpr uint8_t kAck = 0x1;

// The unit a client is counted by: its IPv4 address, or its IPv6 /64 (one host's share).
std::string AddressKey(const asio::ip::address& a) {
  if (!a.is_v6() || a.to_v6().is_v4_mapped())
    return a.is_v6() ? a.to_v6().to_v4().to_string() : a.to_string();
  auto bytes = a.to_v6().to_bytes();
  std::fill(bytes.begin() + 8, bytes.end(), 0);
  return asio::ip::address_v6(bytes).to_string() + "/64";
}

std::string PeerString(const tcp::endpoint& e) {
  const auto a = e.address();
  return (a.is_v4() ? "ipv4:" + a.to_string() : "ipv6:[" + a.to_string() + "]") + ":" +
         std::to_string(e.port());
}

}  // namespace

class Http2Guard::Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(Http2Guard& guard, tcp::socket client, std::string address, std::string peer)
      : guard_(guard),
        client_(std::move(client)),
        upstream_(client_.get_executor()),
        address_(std::move(address)),
        peer_(std::move(peer)),
        streams_(guard.options_.max_new_streams_per_s),
        resets_(guard.options_.max_resets_per_s),
        control_(guard.options_.max_control_frames_per_s) {}

  void Start() {
    const tcp::endpoint up(asio::ip::make_address("127.0.0.1"), guard_.options_.upstream_port);
    upstream_.async_connect(up, [self = shared_from_this()](boost::system::error_code ec) {
      if (ec) return self->Close();
      self->upstream_.set_option(tcp::no_delay(true), ec);
      self->client_.set_option(tcp::no_delay(true), ec);
      const auto local = self->upstream_.local_endpoint(ec);
      if (ec) return self->Close();
      self->upstream_port_ = local.port();
      self->guard_.Register(self->upstream_port_, self->peer_);
      self->ReadClient();
      self->ReadUpstream();
    });
  }

  void Close() {
    if (closed_) return;
    closed_ = true;
    boost::system::error_code ec;
    client_.close(ec);
    upstream_.close(ec);
    guard_.Unregister(upstream_port_, address_);
  }

 private:
  void ReadClient() {
    client_.async_read_some(asio::buffer(up_),
                            [self = shared_from_this()](boost::system::error_code ec, size_t n) {
                              if (ec || self->closed_) return self->Close();
                              self->OnClientBytes(n);
                            });
  }

  void OnClientBytes(size_t n) {
    Counter* over = nullptr;
    const auto now = std::chrono::steady_clock::now();
    const bool ok = client_frames_.Feed(up_.data(), n, [&](const Http2FrameHeader& h) {
      if (over) return;
      switch (h.type) {
        case kHttp2Headers:
          if (h.stream_id > last_stream_id_) {  // a new stream (trailers reuse an open one)
            last_stream_id_ = h.stream_id;
            if (!streams_.Take(now)) over = &guard_.ended_streams_;
          }
          break;
        case kHttp2RstStream:
          if (!resets_.Take(now)) over = &guard_.ended_resets_;
          break;
        case kHttp2Settings:
        case kHttp2Ping:
          if (!(h.flags & kAck) && !control_.Take(now)) over = &guard_.ended_control_;
          break;
        case kHttp2Priority:
          if (!control_.Take(now)) over = &guard_.ended_control_;
          break;
        case kHttp2Data:  // empty DATA frames without END_STREAM carry nothing but work
          if (h.length == 0 && !(h.flags & kAck) && !control_.Take(now))
            over = &guard_.ended_control_;
          break;
        default:
          break;
      }
    });
    if (!ok) {
      guard_.ended_not_http2_.Inc();
      return Close();
    }
    if (over) return EndForAbuse(*over);
    asio::async_write(upstream_, asio::buffer(up_.data(), n),
                      [self = shared_from_this()](boost::system::error_code ec, size_t) {
                        if (ec || self->closed_) return self->Close();
                        self->ReadClient();
                      });
  }

  void ReadUpstream() {
    upstream_.async_read_some(
        asio::buffer(down_), [self = shared_from_this()](boost::system::error_code ec, size_t n) {
          if (ec || self->closed_) return self->Close();
          self->server_frames_.Feed(self->down_.data(), n, [](const Http2FrameHeader&) {});
          self->down_pending_ = true;
          asio::async_write(self->client_, asio::buffer(self->down_.data(), n),
                            [self](boost::system::error_code e, size_t) {
                              self->down_pending_ = false;
                              if (e || self->closed_) return self->Close();
                              if (self->ending_) return self->SendGoawayAndClose();
                              self->ReadUpstream();
                            });
        });
  }

  // The calls of this connection end now (gRPC sees its socket close); the client is told
  // why when the bytes sent to it so far end at a frame boundary.
  void EndForAbuse(Counter& limit) {
    limit.Inc();
    spdlog::get("net")->warn("HTTP/2 guard: closing {} (over a per-connection frame rate)", peer_);
    ending_ = true;
    guard_.Penalize(address_);
    boost::system::error_code ec;
    upstream_.close(ec);
    if (!down_pending_) SendGoawayAndClose();
  }

  void SendGoawayAndClose() {
    if (closed_ || !server_frames_.AtFrameBoundary()) return Close();
    const uint32_t last = last_stream_id_, code = kEnhanceYourCalm;
    goaway_ = {0,
               0,
               8,
               kHttp2Goaway,
               0,
               0,
               0,
               0,
               0,
               static_cast<uint8_t>(last >> 24),
               static_cast<uint8_t>(last >> 16),
               static_cast<uint8_t>(last >> 8),
               static_cast<uint8_t>(last),
               static_cast<uint8_t>(code >> 24),
               static_cast<uint8_t>(code >> 16),
               static_cast<uint8_t>(code >> 8),
               static_cast<uint8_t>(code)};
    asio::async_write(client_, asio::buffer(goaway_),
                      [self = shared_from_this()](boost::system::error_code, size_t) {
                        boost::system::error_code e;
                        self->client_.shutdown(tcp::socket::shutdown_send, e);
                        self->Close();
                      });
  }

  Http2Guard& guard_;
  tcp::socket client_, upstream_;
  const std::string address_, peer_;
  uint16_t upstream_port_ = 0;
  std::array<uint8_t, 16384> up_{}, down_{};
  std::array<uint8_t, 17> goaway_{};
  Http2FrameScanner client_frames_{true}, server_frames_{false};
  TokenBucket streams_, resets_, control_;
  uint32_t last_stream_id_ = 0;
  bool closed_ = false, ending_ = false, down_pending_ = false;
};

namespace {

Counter& Refused(MetricsRegistry& metrics, const std::string& limit) {
  return metrics.GetCounter("fisherposer_refused_total",
                            "Calls and connections refused by a limit or a credential, by limit",
                            "limit=\"" + limit + "\"");
}

Counter& Ended(MetricsRegistry& metrics, const std::string& limit) {
  return metrics.GetCounter("fisherposer_http2_connections_ended_total",
                            "HTTP/2 connections the guard ended, by limit",
                            "limit=\"" + limit + "\"");
}

}  // namespace

Http2Guard::Http2Guard(Http2GuardOptions options, MetricsRegistry& metrics)
    : options_(std::move(options)),
      acceptor_(io_,
                tcp::endpoint(asio::ip::make_address(options_.listen_host), options_.listen_port)),
      refused_total_(Refused(metrics, "grpc.max_connections")),
      refused_per_address_(Refused(metrics, "grpc.max_connections_per_address")),
      refused_cooldown_(Refused(metrics, "grpc.abuse_cooldown_s")),
      ended_streams_(Ended(metrics, "grpc.max_new_streams_per_s")),
      ended_resets_(Ended(metrics, "grpc.max_resets_per_s")),
      ended_control_(Ended(metrics, "grpc.max_control_frames_per_s")),
      ended_not_http2_(Ended(metrics, "not_http2")) {
  metrics.AddGauge("fisherposer_grpc_connections", "gRPC client connections open", [this] {
    std::lock_guard<std::mutex> lock(mu_);
    return static_cast<double>(open_);
  });
  port_ = acceptor_.local_endpoint().port();
  Accept();
  thread_ = std::thread([this] { io_.run(); });
}

Http2Guard::~Http2Guard() { Stop(); }

void Http2Guard::Accept() {
  acceptor_.async_accept([this](boost::system::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || stopped_) return;
    if (!ec) {
      const auto remote = socket.remote_endpoint(ec);
      if (!ec) {
        const std::string address = AddressKey(remote.address());
        bool admitted = false;
        {
          std::lock_guard<std::mutex> lock(mu_);
          const auto penalty = cooldown_.find(address);
          const bool cooling =
              penalty != cooldown_.end() && std::chrono::steady_clock::now() < penalty->second;
          if (cooling) {
            refused_cooldown_.Inc();
          } else if (open_ >= options_.max_connections) {
            refused_total_.Inc();
          } else if (per_address_[address] >= options_.max_connections_per_address) {
            refused_per_address_.Inc();
          } else {
            ++open_;
            ++per_address_[address];
            admitted = true;
          }
          if (per_address_[address] == 0) per_address_.erase(address);
        }
        if (admitted) {
          auto c =
              std::make_shared<Connection>(*this, std::move(socket), address, PeerString(remote));
          {
            std::lock_guard<std::mutex> lock(mu_);
            live_.insert(c);
          }
          c->Start();
        }
      }
    } else {
      // EMFILE and the like: try again shortly rather than spin.
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    Accept();
  });
}

void Http2Guard::Register(uint16_t upstream_local_port, const std::string& client_peer) {
  std::lock_guard<std::mutex> lock(mu_);
  peers_[upstream_local_port] = client_peer;
}

void Http2Guard::Penalize(const std::string& client_address) {
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  if (cooldown_.size() > 65536)  // bounded: forget the expired ones (all, if need be)
    for (auto it = cooldown_.begin(); it != cooldown_.end();)
      it = it->second < now || cooldown_.size() > 65536 ? cooldown_.erase(it) : std::next(it);
  cooldown_[client_address] = now + options_.abuse_cooldown;
}

void Http2Guard::Unregister(uint16_t upstream_local_port, const std::string& client_address) {
  std::lock_guard<std::mutex> lock(mu_);
  if (upstream_local_port) peers_.erase(upstream_local_port);
  --open_;
  const auto it = per_address_.find(client_address);
  if (it != per_address_.end() && --it->second == 0) per_address_.erase(it);
  for (auto l = live_.begin(); l != live_.end();) l = l->expired() ? live_.erase(l) : std::next(l);
}

std::string Http2Guard::ClientPeer(const std::string& grpc_peer) const {
  const std::string prefix = "ipv4:127.0.0.1:";
  if (grpc_peer.compare(0, prefix.size(), prefix) != 0) return grpc_peer;
  unsigned long port = 0;
  try {
    port = std::stoul(grpc_peer.substr(prefix.size()));
  } catch (...) {
    return grpc_peer;
  }
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = peers_.find(static_cast<uint16_t>(port));
  return it == peers_.end() ? grpc_peer : it->second;
}

void Http2Guard::Stop() {
  if (stopped_.exchange(true)) return;
  asio::post(io_, [this] {
    boost::system::error_code ec;
    acceptor_.close(ec);
    std::vector<std::shared_ptr<Connection>> all;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& w : live_)
        if (auto c = w.lock()) all.push_back(std::move(c));
    }
    for (auto& c : all) c->Close();
  });
  if (thread_.joinable()) thread_.join();
}

}  // namespace fisherposer::server
