// Follows the frame boundaries of one direction of an HTTP/2 connection (RFC 9113 §4.1)
// without buffering frames: bytes go in as they arrive, each frame's 9-byte header comes out.
// The client's direction starts with the 24-byte connection preface. Used by the HTTP/2 guard
// to count what a peer makes the server do (new streams, resets, control frames) while the
// bytes pass through untouched.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>

namespace fisherposer::server {

struct Http2FrameHeader {
  uint32_t length = 0;  // payload bytes
  uint8_t type = 0;
  uint8_t flags = 0;
  uint32_t stream_id = 0;
};

// Frame types the guard looks at.
enum Http2FrameType : uint8_t {
  kHttp2Data = 0x0,
  kHttp2Headers = 0x1,
  kHttp2Priority = 0x2,
  kHttp2RstStream = 0x3,
  kHttp2Settings = 0x4,
  kHttp2PushPromise = 0x5,
  kHttp2Ping = 0x6,
  kHttp2Goaway = 0x7,
  kHttp2WindowUpdate = 0x8,
  kHttp2Continuation = 0x9,
};

class Http2FrameScanner {
 public:
  // expect_preface: the client's direction (starts with "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n").
  explicit Http2FrameScanner(bool expect_preface);

  // Consumes bytes; calls on_frame for each frame header completed in them. false when the
  // bytes are not HTTP/2 (a wrong preface); the scanner then stays failed.
  bool Feed(const uint8_t* data, size_t size,
            const std::function<void(const Http2FrameHeader&)>& on_frame);
  // True between frames: what was fed so far ends exactly at a frame's end.
  bool AtFrameBoundary() const {
    return failed_ == false && header_fill_ == 0 && payload_left_ == 0 && preface_left_ == 0;
  }
  bool failed() const { return failed_; }

 private:
  size_t preface_left_;
  uint8_t header_[9] = {};
  size_t header_fill_ = 0;
  uint64_t payload_left_ = 0;
  bool failed_ = false;
};

}  // namespace fisherposer::server
