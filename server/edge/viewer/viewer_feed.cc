#include "server/edge/viewer/viewer_feed.h"

#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <chrono>
#include <deque>
#include <thread>

#include "server/edge/viewer/viewer_messages.h"

namespace fisherposer::server {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

// One open page. Socket work happens on the HTTP thread; Deliver (any worker thread) only
// queues under the mutex and posts the write loop when it is idle. The read loop lives as long
// as the connection and is where it ends: every way of closing makes that read fail, and the
// feed hears of it exactly once.
class ViewerConnection : public PoseSink, public std::enable_shared_from_this<ViewerConnection> {
 public:
  ViewerConnection(ViewerFeed& feed, asio::ip::tcp::socket socket, std::string room,
                   http::request<http::string_body> request, std::shared_ptr<void> hold)
      : feed_(feed),
        ws_(std::move(socket)),
        room_(std::move(room)),
        request_(std::move(request)),
        hold_(std::move(hold)) {}

  const std::string& room() const { return room_; }
  asio::any_io_executor executor() { return ws_.get_executor(); }

  void Start() {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& r) { r.set(http::field::server, "fisherposer"); }));
    ws_.read_message_max(4096);
    auto self = shared_from_this();
    ws_.async_accept(request_, [self](beast::error_code ec) { self->OnAccept(ec); });
  }

  void Deliver(const SharedPoseResult& pose) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return;
    queue_.push_back(pose);
    if (queue_.size() > feed_.options_.queue) {
      queue_.pop_front();
      feed_.dropped_total_.Inc();
    }
    if (!writing_) {
      writing_ = true;
      asio::post(ws_.get_executor(), [self = shared_from_this()] { self->WriteNext(); });
    }
  }

  // Shutdown: a close frame, then the read loop ends when the page answers (or the socket
  // times out).
  void GoAway() {
    if (!MarkClosed()) return;
    auto self = shared_from_this();
    ws_.async_close(websocket::close_code::going_away, [self](beast::error_code) {});
  }

 private:
  // No more poses for this page (what it had queued is dropped); false when it already was.
  bool MarkClosed() {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return false;
    closed_ = true;
    queue_.clear();
    return true;
  }

  void OnAccept(beast::error_code ec) {
    if (ec) {
      feed_.Closed(this);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      out_ = ViewerHelloJson(room_, feed_.options_.thresholds);
      writing_ = true;  // before the hub can call Deliver
    }
    feed_.Subscribed(shared_from_this());
    ws_.text(true);
    ws_.async_write(asio::buffer(out_),
                    [self = shared_from_this()](beast::error_code e, size_t) { self->OnWrite(e); });
    ReadNext();
  }

  void WriteNext() {
    SharedPoseResult pose;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (closed_ || queue_.empty()) {
        writing_ = false;
        return;
      }
      pose = queue_.front();
      queue_.pop_front();
    }
    out_ = ViewerPoseJson(*pose, SteadyToUnixNs());
    ws_.async_write(asio::buffer(out_),
                    [self = shared_from_this()](beast::error_code e, size_t) { self->OnWrite(e); });
  }

  void OnWrite(beast::error_code ec) {
    if (!ec) {
      WriteNext();
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      writing_ = false;
    }
    if (!MarkClosed()) return;
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().close(ignored);  // ends the read loop
  }

  void ReadNext() {
    ws_.async_read(read_buffer_, [self = shared_from_this()](beast::error_code ec, size_t n) {
      if (ec) {
        self->MarkClosed();
        beast::error_code ignored;
        beast::get_lowest_layer(self->ws_).socket().close(ignored);
        self->feed_.Closed(self.get());
        return;
      }
      self->read_buffer_.consume(n);
      self->ReadNext();
    });
  }

  ViewerFeed& feed_;
  websocket::stream<beast::tcp_stream> ws_;
  const std::string room_;
  http::request<http::string_body> request_;
  std::shared_ptr<void> hold_;  // the HTTP endpoint's count of this connection
  beast::flat_buffer read_buffer_;
  std::string out_;  // the frame being written (one write at a time)
  std::mutex mu_;
  std::deque<SharedPoseResult> queue_;
  bool writing_ = false, closed_ = false;
};

ViewerFeed::ViewerFeed(PoseHub& hub, ViewerFeedOptions options, MetricsRegistry& metrics)
    : hub_(hub),
      options_(options),
      connections_total_(metrics.GetCounter("fisherposer_viewer_connections_total",
                                            "web viewer WebSockets accepted")),
      dropped_total_(metrics.GetCounter(
          "fisherposer_viewer_poses_dropped_total",
          "poses a web viewer page fell too far behind to receive (oldest dropped)")),
      open_(std::make_shared<std::atomic<int64_t>>(0)) {
  auto open = open_;
  metrics.AddGauge("fisherposer_viewers", "open web viewer pages",
                   [open] { return static_cast<double>(open->load()); });
}

ViewerFeed::~ViewerFeed() { Stop(0); }

bool ViewerFeed::Full() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stopped_ || entries_.size() + pending_ >= options_.max_clients;
}

size_t ViewerFeed::clients() const {
  std::lock_guard<std::mutex> lock(mu_);
  return entries_.size();
}

void ViewerFeed::Accept(asio::ip::tcp::socket socket, http::request<http::string_body> request,
                        const std::string& room, std::shared_ptr<void> hold) {
  auto c = std::make_shared<ViewerConnection>(*this, std::move(socket), room, std::move(request),
                                              std::move(hold));
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++pending_;
  }
  c->Start();
}

void ViewerFeed::Subscribed(const std::shared_ptr<ViewerConnection>& c) {
  SubscriptionFilter filter;
  filter.room = c->room();
  filter.everyone = filter.room.empty();
  std::lock_guard<std::mutex> lock(mu_);
  --pending_;
  if (stopped_) {
    asio::post(c->executor(), [c] { c->GoAway(); });
    entries_.push_back({c, c.get(), 0});
    return;
  }
  entries_.push_back({c, c.get(), hub_.Add(filter, c)});
  open_->fetch_add(1);
  connections_total_.Inc();
}

void ViewerFeed::Closed(ViewerConnection* c) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it =
      std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.raw == c; });
  if (it == entries_.end()) {  // the handshake failed
    --pending_;
    return;
  }
  if (it->token) {
    hub_.Remove(it->token);
    open_->fetch_sub(1);
  }
  entries_.erase(it);
}

void ViewerFeed::Stop(int grace_ms) {
  std::vector<std::shared_ptr<ViewerConnection>> live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopped_) return;
    stopped_ = true;
    for (auto& e : entries_) {
      if (e.token) {
        hub_.Remove(e.token);
        open_->fetch_sub(1);
        e.token = 0;
      }
      if (auto c = e.connection.lock()) live.push_back(std::move(c));
    }
  }
  for (auto& c : live) asio::post(c->executor(), [c] { c->GoAway(); });
  live.clear();
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(grace_ms);
  while (clients() > 0 && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

}  // namespace fisherposer::server
