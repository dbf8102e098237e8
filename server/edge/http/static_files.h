// Read-only files under one directory, for the HTTP endpoint (the web viewer's page, script
// and the vendored three.js). A URL path maps to a file only if it stays inside the root after
// normalisation: "..", absolute paths, backslashes, NULs and percent-encodings are refused, so
// no request can read outside it. Directories serve their index.html.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace fisherposer::server {

struct StaticFile {
  std::string body;
  std::string content_type;
};

class StaticFiles {
 public:
  explicit StaticFiles(std::string root);
  const std::string& root() const { return root_; }
  // `path` is the part of the URL after the mount point, without the query ("" or "app.js").
  std::optional<StaticFile> Lookup(std::string_view path) const;

  static std::string ContentType(std::string_view file_name);

 private:
  std::string root_;
};

}  // namespace fisherposer::server
