#include "server/edge/grpc/http2_frame_scanner.h"

#include <algorithm>

namespace fisherposer::server {
namespace {
constexpr char kPreface[] = "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";
constexpr size_t kPrefaceSize = sizeof(kPreface) - 1;
}  // namespace

Http2FrameScanner::Http2FrameScanner(bool expect_preface)
    : preface_left_(expect_preface ? kPrefaceSize : 0) {}

bool Http2FrameScanner::Feed(const uint8_t* data, size_t size,
                             const std::function<void(const Http2FrameHeader&)>& on_frame) {
  if (failed_) return false;
  size_t i = 0;
  while (i < size) {
    if (preface_left_ > 0) {
      const size_t at = kPrefaceSize - preface_left_;
      if (static_cast<char>(data[i]) != kPreface[at]) {
        failed_ = true;
        return false;
      }
      --preface_left_;
      ++i;
    } else if (payload_left_ > 0) {
      const size_t n = static_cast<size_t>(std::min<uint64_t>(payload_left_, size - i));
      payload_left_ -= n;
      i += n;
    } else {
      header_[header_fill_++] = data[i++];
      if (header_fill_ < sizeof(header_)) continue;
      header_fill_ = 0;
      Http2FrameHeader h;
      h.length = (uint32_t{header_[0]} << 16) | (uint32_t{header_[1]} << 8) | header_[2];
      h.type = header_[3];
      h.flags = header_[4];
      h.stream_id = ((uint32_t{header_[5]} << 24) | (uint32_t{header_[6]} << 16) |
                     (uint32_t{header_[7]} << 8) | header_[8]) &
                    0x7fffffffu;
      payload_left_ = h.length;
      on_frame(h);
    }
  }
  return true;
}

}  // namespace fisherposer::server
