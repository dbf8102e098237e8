#include "server/edge/http_endpoint.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <memory>

namespace fisherposer::server {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;

namespace {

struct Connection : std::enable_shared_from_this<Connection> {
  Connection(asio::ip::tcp::socket s, const std::function<std::string()>& m,
             const std::function<bool()>& r)
      : socket(std::move(s)), metrics(m), ready(r) {}
  void Start() {
    auto self = shared_from_this();
    http::async_read(socket, buffer, request, [self](beast::error_code ec, size_t) {
      if (!ec) self->Respond();
    });
  }
  void Respond() {
    response.version(request.version());
    response.keep_alive(false);
    response.set(http::field::server, "fisherposer");
    const std::string target(request.target());
    if (request.method() != http::verb::get) {
      response.result(http::status::method_not_allowed);
      response.body() = "GET only\n";
    } else if (target == "/metrics") {
      response.result(http::status::ok);
      response.set(http::field::content_type, "text/plain; version=0.0.4");
      response.body() = metrics();
    } else if (target == "/healthz") {
      const bool ok = ready();
      response.result(ok ? http::status::ok : http::status::service_unavailable);
      response.body() = ok ? "serving\n" : "not serving\n";
    } else {
      response.result(http::status::not_found);
      response.body() = "endpoints: /metrics /healthz\n";
    }
    response.prepare_payload();
    auto self = shared_from_this();
    http::async_write(socket, response, [self](beast::error_code, size_t) {
      beast::error_code ignored;
      self->socket.shutdown(asio::ip::tcp::socket::shutdown_send, ignored);
    });
  }
  asio::ip::tcp::socket socket;
  const std::function<std::string()>& metrics;
  const std::function<bool()>& ready;
  beast::flat_buffer buffer;
  http::request<http::string_body> request;
  http::response<http::string_body> response;
};

}  // namespace

HttpEndpoint::HttpEndpoint(const std::string& address, uint16_t port,
                           std::function<std::string()> metrics_text, std::function<bool()> ready)
    : acceptor_(io_, asio::ip::tcp::endpoint(asio::ip::make_address(address), port)),
      metrics_text_(std::move(metrics_text)),
      ready_(std::move(ready)) {
  port_ = acceptor_.local_endpoint().port();
  Accept();
  thread_ = std::thread([this] { io_.run(); });
}

HttpEndpoint::~HttpEndpoint() { Stop(); }

void HttpEndpoint::Stop() {
  io_.stop();
  if (thread_.joinable()) thread_.join();
}

void HttpEndpoint::Accept() {
  acceptor_.async_accept([this](beast::error_code ec, asio::ip::tcp::socket socket) {
    if (ec == asio::error::operation_aborted) return;
    if (!ec) std::make_shared<Connection>(std::move(socket), metrics_text_, ready_)->Start();
    Accept();
  });
}

}  // namespace fisherposer::server
