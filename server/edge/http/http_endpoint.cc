#include "server/edge/http/http_endpoint.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <chrono>
#include <memory>
#include <mutex>

#include "server/auth/token_policy.h"
#include "server/edge/http/url_query.h"

namespace fisherposer::server {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

namespace {

// A short text answer (errors, health, refusals).
Response PlainText(const Request& req, http::status status, std::string body) {
  Response r{status, req.version()};
  r.set(http::field::server, "fisherposer");
  r.set(http::field::content_type, "text/plain");
  r.body() = std::move(body);
  return r;
}

}  // namespace

bool HostIsAddress(std::string_view host_header) {
  std::string host(host_header);
  if (!host.empty() && host.front() == '[') {  // [v6]:port
    const auto end = host.find(']');
    if (end == std::string::npos) return false;
    host = host.substr(1, end - 1);
  } else if (const auto colon = host.rfind(':'); colon != std::string::npos) {
    host = host.substr(0, colon);
  }
  if (host == "localhost") return true;
  boost::system::error_code ec;
  asio::ip::make_address(host, ec);
  return !ec;
}

struct HttpEndpoint::Router {
  explicit Router(HttpEndpointOptions o) : options(std::move(o)), auth(options.viewer_tokens) {
    if (!options.viewer_root.empty()) files.emplace(options.viewer_root);
  }

  std::shared_ptr<ViewerFeed> Feed() const {
    std::lock_guard<std::mutex> lock(mu);
    return feed;
  }

  // A refusal for a viewer WebSocket request, or nothing when it may upgrade.
  std::optional<Response> RefuseViewer(const RequestTarget& target, const Request& req) const {
    const auto refuse = [&](http::status status, const std::string& why) {
      Response r = PlainText(req, status, why + "\n");
      r.keep_alive(false);
      return r;
    };
    // A browser names the page that opens a WebSocket; only the daemon's own page may read
    // the feed, so another site open in the operator's browser cannot (programs that send no
    // Origin are not browsers and are let through, to the token check).
    // The daemon's own origin is the Host header only when that host is an address (or
    // localhost): a name could be an attacker's domain rebound to this address (DNS
    // rebinding), whose pages would send a matching Host and Origin. Named hosts go in
    // viewer.allowed_origins.
    const auto origin = req[http::field::origin];
    if (!origin.empty()) {
      const std::string host(req[http::field::host]);
      const auto& allowed = options.viewer_origins;
      const bool own =
          HostIsAddress(host) && (origin == "http://" + host || origin == "https://" + host);
      if (!own && std::find(allowed.begin(), allowed.end(), std::string(origin)) == allowed.end())
        return refuse(http::status::forbidden, "cross-origin viewer connections are refused");
    }
    if (target.Param("room").size() > 128)
      return refuse(http::status::bad_request, "room over 128 bytes");
    if (auth.enabled()) {
      const auto grant = auth.Lookup(target.Param("token"));
      if (!grant)
        return refuse(http::status::unauthorized, "the viewer needs ?token=<one of auth.tokens>");
      const std::string room = target.Param("room");
      if (room.empty() ? !grant->all_rooms : !grant->Allows(room))
        return refuse(http::status::forbidden, room.empty()
                                                   ? "this token is scoped to rooms: pass ?room="
                                                   : "this token is not allowed for that room");
    }
    const auto f = Feed();
    if (!f) return refuse(http::status::service_unavailable, "the daemon is starting");
    if (f->Full())
      return refuse(http::status::service_unavailable, "too many viewers (viewer.max_clients)");
    return std::nullopt;
  }

  Response Respond(const RequestTarget& target, const Request& req) const {
    const std::string& path = target.path;
    const std::string viewer_prefix = "/viewer/";
    Response r{http::status::ok, req.version()};
    if (req.method() != http::verb::get) {
      r = PlainText(req, http::status::method_not_allowed, "GET only\n");
    } else if (path == "/metrics") {
      r = PlainText(req, http::status::ok, options.metrics_text());
      r.set(http::field::content_type, "text/plain; version=0.0.4");
    } else if (path == "/healthz") {
      const bool ok = options.ready();
      r = PlainText(req, ok ? http::status::ok : http::status::service_unavailable,
                    ok ? "serving\n" : "not serving\n");
    } else if (path == "/" || path == "/viewer") {
      r = PlainText(req, path == "/" ? http::status::found : http::status::moved_permanently, "");
      r.set(http::field::location, "/viewer/");
    } else if (path == "/viewer/ws") {
      r = PlainText(req, http::status::upgrade_required, "the live feed is a WebSocket\n");
    } else if (path.compare(0, viewer_prefix.size(), viewer_prefix) == 0) {
      auto file =
          files ? files->Lookup(std::string_view(path).substr(viewer_prefix.size())) : std::nullopt;
      if (file) {
        r = PlainText(req, http::status::ok, std::move(file->body));
        r.set(http::field::content_type, file->content_type);
        r.set(http::field::cache_control, "no-cache");
      } else {
        r = PlainText(req, http::status::not_found,
                      files ? "no such viewer file\n"
                            : "the viewer's files are not installed (viewer.root)\n");
      }
    } else {
      r = PlainText(req, http::status::not_found, "endpoints: /metrics /healthz /viewer/\n");
    }
    r.keep_alive(req.keep_alive());
    return r;
  }

  const HttpEndpointOptions options;
  const TokenPolicy auth;
  std::optional<StaticFiles> files;
  mutable std::mutex mu;
  std::shared_ptr<ViewerFeed> feed;
};

namespace {

// One HTTP/1.1 connection: requests in turn until the peer closes, idles out (30 s) or
// upgrades to the viewer's WebSocket, which then belongs to the feed.
class HttpConnection : public std::enable_shared_from_this<HttpConnection> {
 public:
  HttpConnection(asio::ip::tcp::socket socket, std::shared_ptr<const HttpEndpoint::Router> router,
                 std::shared_ptr<std::atomic<size_t>> open)
      : stream_(std::move(socket)), router_(std::move(router)), open_(std::move(open)) {
    ++*open_;
  }
  ~HttpConnection() { --*open_; }

  void Read() {
    parser_.emplace();
    parser_->body_limit(16 * 1024);
    parser_->header_limit(static_cast<uint32_t>(router_->options.max_header_bytes));
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, size_t) { self->OnRead(ec); });
  }

 private:
  void OnRead(beast::error_code ec) {
    if (ec == http::error::header_limit) {
      response_ = Response{http::status::request_header_fields_too_large, 11};
      response_.set(http::field::content_type, "text/plain");
      response_.body() = "request header over http.max_header_bytes\n";
      response_.keep_alive(false);
      response_.prepare_payload();
      http::async_write(stream_, response_,
                        [self = shared_from_this()](beast::error_code e, size_t) {
                          self->stream_.socket().shutdown(asio::ip::tcp::socket::shutdown_send, e);
                        });
      return;
    }
    if (ec) {
      stream_.socket().shutdown(asio::ip::tcp::socket::shutdown_send, ec);
      return;
    }
    Request req = parser_->release();
    const RequestTarget target =
        ParseRequestTarget(std::string_view(req.target().data(), req.target().size()));
    if (target.path == "/viewer/ws" && websocket::is_upgrade(req)) {
      auto refusal = router_->RefuseViewer(target, req);
      if (!refusal) {
        stream_.expires_never();
        router_->Feed()->Accept(stream_.release_socket(), std::move(req), target.Param("room"));
        return;
      }
      response_ = std::move(*refusal);
    } else {
      response_ = router_->Respond(target, req);
    }
    response_.prepare_payload();
    http::async_write(stream_, response_, [self = shared_from_this()](beast::error_code e, size_t) {
      if (e || !self->response_.keep_alive()) {
        self->stream_.socket().shutdown(asio::ip::tcp::socket::shutdown_send, e);
        return;
      }
      self->Read();
    });
  }

  beast::tcp_stream stream_;
  std::shared_ptr<const HttpEndpoint::Router> router_;
  std::shared_ptr<std::atomic<size_t>> open_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  Response response_;
};

}  // namespace

HttpEndpoint::HttpEndpoint(HttpEndpointOptions options)
    : acceptor_(io_,
                asio::ip::tcp::endpoint(asio::ip::make_address(options.address), options.port)),
      backoff_timer_(io_),
      open_connections_(std::make_shared<std::atomic<size_t>>(0)) {
  if (options.metrics) {
    accept_errors_ = &options.metrics->GetCounter("fisherposer_http_accept_errors_total",
                                                  "HTTP accept failures (e.g. EMFILE), backed off");
    refused_connections_ = &options.metrics->GetCounter(
        "fisherposer_refused_total",
        "Calls and connections refused by a limit or a credential, by limit",
        "limit=\"http.max_connections\"");
    options.metrics->AddGauge("fisherposer_http_connections", "HTTP connections open",
                              [open = open_connections_] { return static_cast<double>(*open); });
  }
  router_ = std::make_shared<Router>(std::move(options));
  port_ = acceptor_.local_endpoint().port();
  Accept();
  thread_ = std::thread([this] { io_.run(); });
}

HttpEndpoint::~HttpEndpoint() { Stop(); }

void HttpEndpoint::AttachViewerFeed(PoseHub& hub, ViewerFeedOptions options,
                                    MetricsRegistry& metrics) {
  auto feed = std::make_shared<ViewerFeed>(hub, options, metrics);
  std::lock_guard<std::mutex> lock(router_->mu);
  router_->feed = std::move(feed);
}

void HttpEndpoint::Stop() {
  if (stopped_.exchange(true)) return;
  if (auto feed = router_->Feed()) feed->Stop();  // close frames go out on the running thread
  io_.stop();
  if (thread_.joinable()) thread_.join();
}

void HttpEndpoint::Accept() {
  acceptor_.async_accept([this](beast::error_code ec, asio::ip::tcp::socket socket) {
    if (ec == asio::error::operation_aborted) return;
    if (ec) {  // EMFILE, ENFILE, ENOBUFS...: the pending connection stays in the backlog
      if (accept_errors_) accept_errors_->Inc();
      return AcceptLater();
    }
    backoff_ = std::chrono::milliseconds(0);
    if (*open_connections_ >= router_->options.max_connections) {
      if (refused_connections_) refused_connections_->Inc();
      socket.close(ec);
    } else {
      std::make_shared<HttpConnection>(std::move(socket), router_, open_connections_)->Read();
    }
    Accept();
  });
}

void HttpEndpoint::AcceptLater() {
  backoff_ = std::min(std::chrono::milliseconds(1000),
                      std::max(std::chrono::milliseconds(10), backoff_ * 2));
  backoff_timer_.expires_after(backoff_);
  backoff_timer_.async_wait([this](beast::error_code ec) {
    if (!ec) Accept();
  });
}

}  // namespace fisherposer::server
