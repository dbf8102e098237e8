#include "server/edge/http_endpoint.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <chrono>
#include <memory>
#include <mutex>

#include "server/edge/bearer_auth.h"
#include "server/edge/url_query.h"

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
    const auto origin = req[http::field::origin];
    if (!origin.empty()) {
      const std::string host(req[http::field::host]);
      const auto& allowed = options.viewer_origins;
      if (origin != "http://" + host && origin != "https://" + host &&
          std::find(allowed.begin(), allowed.end(), std::string(origin)) == allowed.end())
        return refuse(http::status::forbidden, "cross-origin viewer connections are refused");
    }
    if (target.Param("room").size() > 128)
      return refuse(http::status::bad_request, "room over 128 bytes");
    if (auth.enabled() && !auth.Accepts(target.Param("token")))
      return refuse(http::status::unauthorized, "the viewer needs ?token=<one of auth.tokens>");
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
  const BearerAuth auth;
  std::optional<StaticFiles> files;
  mutable std::mutex mu;
  std::shared_ptr<ViewerFeed> feed;
};

namespace {

// One HTTP/1.1 connection: requests in turn until the peer closes, idles out (30 s) or
// upgrades to the viewer's WebSocket, which then belongs to the feed.
class HttpConnection : public std::enable_shared_from_this<HttpConnection> {
 public:
  HttpConnection(asio::ip::tcp::socket socket, std::shared_ptr<const HttpEndpoint::Router> router)
      : stream_(std::move(socket)), router_(std::move(router)) {}

  void Read() {
    parser_.emplace();
    parser_->body_limit(16 * 1024);
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, size_t) { self->OnRead(ec); });
  }

 private:
  void OnRead(beast::error_code ec) {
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
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  Response response_;
};

}  // namespace

HttpEndpoint::HttpEndpoint(HttpEndpointOptions options)
    : acceptor_(io_,
                asio::ip::tcp::endpoint(asio::ip::make_address(options.address), options.port)),
      router_(std::make_shared<Router>(std::move(options))) {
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
    if (!ec) std::make_shared<HttpConnection>(std::move(socket), router_)->Read();
    Accept();
  });
}

}  // namespace fisherposer::server
