#include "server/edge/udp/udp_listener.h"

#include <spdlog/spdlog.h>

#include "server/edge/wire/proto_conversion.h"
#include "server/net/udp_datagram.h"

namespace fisherposer::server {
namespace asio = boost::asio;

UdpListener::UdpListener(TrackingCore& core, const std::string& address, uint16_t port,
                         IngressRecorder* recorder, StallMonitor* monitor)
    : core_(core),
      recorder_(recorder),
      monitor_(monitor),
      socket_(io_, asio::ip::udp::endpoint(asio::ip::make_address(address), port)),
      datagrams_(
          core.metrics().GetCounter("fisherposer_udp_datagrams_total", "UDP datagrams received")) {
  port_ = socket_.local_endpoint().port();
  Receive();
  thread_ = std::thread([this] { io_.run(); });
}

UdpListener::~UdpListener() { Stop(); }

void UdpListener::Stop() {
  io_.stop();
  if (thread_.joinable()) thread_.join();
}

void UdpListener::Receive() {
  socket_.async_receive_from(asio::buffer(buffer_), sender_,
                             [this](const boost::system::error_code& ec, size_t n) {
                               if (ec == asio::error::operation_aborted) return;
                               if (!ec) Handle(n);
                               Receive();
                             });
}

void UdpListener::Handle(size_t bytes) {
  StallMonitor::Busy busy(monitor_, "udp");
  datagrams_.Inc();
  const uint64_t received = core_.clock().NowNs();
  LiveSessionHandle h;
  const auto decoded =
      DecodeUdpDatagram(std::string_view(buffer_.data(), bytes),
                        [&](const std::string& id) -> std::optional<SessionSecret> {
                          h = core_.Find(id);
                          if (!h) return std::nullopt;
                          return h->info.secret;
                        });
  if (!decoded.datagram) return core_.CountDrop(decoded.reason);
  const auto& d = *decoded.datagram;
  // Replays are refused before they count as activity: only a fresh, authenticated datagram
  // keeps a session alive.
  if (core_.CheckReplay(h, d.sequence)) return;  // counted
  v1::TrackerFrame frame;
  if (!frame.ParseFromArray(d.payload.data(), static_cast<int>(d.payload.size())))
    return core_.CountDrop(DropReason::kUdpBadPayload);
  if (frame.session_id() != d.session_id || frame.sequence() != d.sequence)
    return core_.CountDrop(DropReason::kUdpHeaderMismatch);
  if (!core_.Touch(h)) return core_.CountDrop(DropReason::kUdpUnknownSession);  // closed since
  const auto verdict = core_.Ingest(h, FromProto(frame), received);
  if (recorder_ && verdict.accepted) recorder_->Record(d.session_id, frame, received);
}

}  // namespace fisherposer::server
