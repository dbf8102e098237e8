// A plain HTTP/1.1 request to 127.0.0.1 for tests: the whole response (status line, headers,
// body) read until the server closes.
#pragma once

#include <boost/asio.hpp>

#include <string>

namespace fisherposer::testing {

// GET `target`, or `raw` sent as it is when given.
inline std::string HttpGet(int port, const std::string& target, const std::string& raw = "") {
  namespace asio = boost::asio;
  asio::io_context io;
  asio::ip::tcp::socket s(io);
  s.connect({asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(port)});
  const std::string req =
      raw.empty() ? "GET " + target + " HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n"
                  : raw;
  asio::write(s, asio::buffer(req));
  std::string out;
  boost::system::error_code ec;
  char buf[4096];
  for (;;) {
    const size_t n = s.read_some(asio::buffer(buf), ec);
    out.append(buf, n);
    if (ec) break;
  }
  return out;
}

}  // namespace fisherposer::testing
