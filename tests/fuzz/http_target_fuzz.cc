// The HTTP request target parser and the static file lookup: nothing outside the root is ever
// returned (checked against the one file that lives beside the root).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "server/edge/http/static_files.h"
#include "server/edge/http/url_query.h"

using namespace fisherposer::server;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string base = [] {
    char tmpl[] = "/tmp/fp-fuzz-http-XXXXXX";
    const std::string d = mkdtemp(tmpl);
    std::filesystem::create_directories(d + "/root/sub");
    std::ofstream(d + "/root/index.html") << "page";
    std::ofstream(d + "/root/sub/a.js") << "script";
    std::ofstream(d + "/secret.txt") << "SECRET";
    return d;
  }();
  static const StaticFiles files(base + "/root");
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto target = ParseRequestTarget(text);
  target.Param("room");
  target.Param("token");
  for (std::string_view path : {std::string_view(target.path), text}) {
    const auto file = files.Lookup(path);
    if (file && file->body.find("SECRET") != std::string::npos) std::abort();  // escaped the root
  }
  return 0;
}
