#include "server/edge/udp_listener.h"

#include <spdlog/spdlog.h>

#include "server/edge/proto_conversion.h"
#include "server/net/udp_datagram.h"

namespace fisherposer::server {
namespace asio = boost::asio;

UdpListener::UdpListener(TrackingCore& core, const std::string& address, uint16_t port,
                         IngressRecorder* recorder)
    : core_(core),
      recorder_(recorder),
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
  datagrams_.Inc();
  const uint64_t received = core_.clock().NowNs();
  const auto decoded =
      DecodeUdpDatagram(std::string_view(buffer_.data(), bytes),
                        [this](const std::string& id) -> std::optional<SessionSecret> {
                          const auto h = core_.Find(id);
                          if (!h) return std::nullopt;
                          return h->info.secret;
                        });
  if (!decoded.datagram) {
    core_.CountDrop(std::string("udp_") + std::string(UdpDropReasonName(decoded.reason)));
    return;
  }
  const auto& d = *decoded.datagram;
  const auto h = core_.Touch(d.session_id);
  if (!h) return core_.CountDrop("udp_unknown_session");
  {
    std::lock_guard<std::mutex> lock(h->mu);
    const auto verdict = h->state->anti_replay().CheckAndUpdate(d.sequence);
    if (verdict != AntiReplayWindow::Verdict::kAccept)
      return core_.CountDrop(verdict == AntiReplayWindow::Verdict::kReplay ? "udp_replay"
                                                                           : "udp_too_old");
  }
  v1::TrackerFrame frame;
  if (!frame.ParseFromArray(d.payload.data(), static_cast<int>(d.payload.size())))
    return core_.CountDrop("udp_bad_payload");
  if (frame.session_id() != d.session_id || frame.sequence() != d.sequence)
    return core_.CountDrop("udp_header_mismatch");
  if (recorder_) recorder_->Record(d.session_id, frame, received);
  core_.Ingest(h, FromProto(frame), received);
}

}  // namespace fisherposer::server
