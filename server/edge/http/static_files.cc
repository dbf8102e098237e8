#include "server/edge/http/static_files.h"

#include <filesystem>
#include <fstream>
#include <sstream>

namespace fisherposer::server {
namespace fs = std::filesystem;

StaticFiles::StaticFiles(std::string root) : root_(std::move(root)) {}

std::string StaticFiles::ContentType(std::string_view name) {
  const auto ends = [&](std::string_view ext) {
    return name.size() >= ext.size() && name.substr(name.size() - ext.size()) == ext;
  };
  if (ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js") || ends(".mjs")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  if (ends(".json")) return "application/json";
  if (ends(".svg")) return "image/svg+xml";
  if (ends(".png")) return "image/png";
  if (ends(".ico")) return "image/x-icon";
  return "application/octet-stream";
}

std::optional<StaticFile> StaticFiles::Lookup(std::string_view path) const {
  if (path.find_first_of(std::string_view("\\%\0", 3)) != std::string_view::npos)
    return std::nullopt;
  if (!path.empty() && path.front() == '/') return std::nullopt;
  fs::path relative;
  size_t start = 0;
  while (start <= path.size()) {
    const size_t end = std::min(path.find('/', start), path.size());
    const std::string_view part = path.substr(start, end - start);
    if (part == "..") return std::nullopt;
    if (!part.empty() && part != ".") relative /= std::string(part);
    start = end + 1;
  }
  fs::path file = fs::path(root_) / relative;
  std::error_code ec;
  if (fs::is_directory(file, ec)) file /= "index.html";
  if (!fs::is_regular_file(file, ec)) return std::nullopt;
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;
  std::stringstream s;
  s << in.rdbuf();
  return StaticFile{s.str(), ContentType(file.filename().string())};
}

}  // namespace fisherposer::server
