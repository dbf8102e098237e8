// A raw HTTP/2 client over a plain socket, for attacking the daemon's gRPC port the way a
// hostile peer would (no gRPC library involved): the connection preface, SETTINGS, and a
// stream opened with HEADERS then cancelled at once with RST_STREAM, repeated (HTTP/2 rapid
// reset, CVE-2023-44487). Headers are HPACK literals without indexing or Huffman coding.
#pragma once

#include <boost/asio.hpp>

#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace fisherposer::testing {

inline void AppendHttp2Frame(std::string& out, uint8_t type, uint8_t flags, uint32_t stream,
                             const std::string& payload) {
  const auto n = static_cast<uint32_t>(payload.size());
  const char header[9] = {static_cast<char>(n >> 16),
                          static_cast<char>(n >> 8),
                          static_cast<char>(n),
                          static_cast<char>(type),
                          static_cast<char>(flags),
                          static_cast<char>(stream >> 24),
                          static_cast<char>(stream >> 16),
                          static_cast<char>(stream >> 8),
                          static_cast<char>(stream)};
  out.append(header, 9);
  out += payload;
}

// An HPACK header block of literal fields (each name and value under 127 bytes).
inline std::string HpackLiterals(const std::vector<std::pair<std::string, std::string>>& fields) {
  std::string block;
  for (const auto& [name, value] : fields) {
    block += '\0';  // literal without indexing, new name
    block += static_cast<char>(name.size());
    block += name;
    block += static_cast<char>(value.size());
    block += value;
  }
  return block;
}

struct RapidResetResult {
  size_t pairs_sent = 0;     // HEADERS + RST_STREAM pairs written before the socket failed
  bool goaway = false;       // the server sent GOAWAY
  uint32_t goaway_code = 0;  // its error code (0xb: ENHANCE_YOUR_CALM)
  bool closed = false;       // the server closed the connection
  double seconds = 0;
};

// Opens one connection to 127.0.0.1:port and sends up to `pairs` stream-open/cancel pairs
// (batches of 100), then reads what the server says until it closes or `read_timeout` passes.
// `source`: the local address to connect from (any of 127.0.0.0/8: another "client").
inline RapidResetResult RapidReset(
    uint16_t port, size_t pairs,
    std::chrono::milliseconds read_timeout = std::chrono::milliseconds(3000),
    const char* source = "127.0.0.1") {
  namespace asio = boost::asio;
  RapidResetResult r;
  const auto start = std::chrono::steady_clock::now();
  asio::io_context io;
  asio::ip::tcp::socket s(io);
  s.open(asio::ip::tcp::v4());
  s.bind({asio::ip::make_address(source), 0});
  boost::system::error_code ec;
  s.connect({asio::ip::make_address("127.0.0.1"), port}, ec);
  if (ec) {  // refused at once (a cap or a cool-down)
    r.closed = true;
    return r;
  }
  s.set_option(asio::ip::tcp::no_delay(true));
  std::string hello = "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";
  AppendHttp2Frame(hello, 0x4, 0, 0, "");  // SETTINGS
  asio::write(s, asio::buffer(hello), ec);
  const std::string block = HpackLiterals({{":method", "POST"},
                                           {":scheme", "http"},
                                           {":path", "/fisherposer.v1.Tracking/Stream"},
                                           {":authority", "127.0.0.1"},
                                           {"content-type", "application/grpc"},
                                           {"te", "trailers"}});
  const std::string cancel("\0\0\0\x8", 4);
  uint32_t stream = 1;
  while (!ec && r.pairs_sent < pairs) {
    std::string batch;
    size_t in_batch = 0;
    for (; in_batch < 100 && r.pairs_sent + in_batch < pairs; ++in_batch, stream += 2) {
      AppendHttp2Frame(batch, 0x1, 0x4, stream, block);  // HEADERS, END_HEADERS
      AppendHttp2Frame(batch, 0x3, 0, stream, cancel);   // RST_STREAM CANCEL
    }
    asio::write(s, asio::buffer(batch), ec);
    if (!ec) r.pairs_sent += in_batch;
  }
  // What came back: frames until EOF or the timeout.
  std::string in;
  const auto deadline = std::chrono::steady_clock::now() + read_timeout;
  s.non_blocking(true);
  char buf[16384];
  while (std::chrono::steady_clock::now() < deadline) {
    boost::system::error_code rec;
    const size_t n = s.read_some(asio::buffer(buf), rec);
    if (rec == asio::error::would_block) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      continue;
    }
    in.append(buf, n);
    if (rec) {
      r.closed = true;
      break;
    }
  }
  for (size_t at = 0; at + 9 <= in.size();) {
    const uint32_t len = (uint32_t{static_cast<uint8_t>(in[at])} << 16) |
                         (uint32_t{static_cast<uint8_t>(in[at + 1])} << 8) |
                         static_cast<uint8_t>(in[at + 2]);
    const auto type = static_cast<uint8_t>(in[at + 3]);
    if (type == 0x7 && at + 9 + 8 <= in.size()) {
      r.goaway = true;
      r.goaway_code = 0;
      for (int i = 0; i < 4; ++i)
        r.goaway_code = (r.goaway_code << 8) | static_cast<uint8_t>(in[at + 13 + i]);
    }
    at += 9 + len;
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace fisherposer::testing
