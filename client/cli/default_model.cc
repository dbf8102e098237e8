#include <filesystem>

#include "client/cli/command.h"

namespace fisherposer::cli {
namespace {

// An installed program (a container image, a package) finds its files beside it, in
// <prefix>/share/fisherposer/; a program run from its build tree finds them where the build
// recorded (the source tree and build/share/viewer).
std::string Installed(const std::string& name) {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  const auto path = exe.parent_path().parent_path() / "share" / "fisherposer" / name;
  return std::filesystem::exists(path, ec) ? path.string() : "";
}

}  // namespace

std::string DefaultModelPath() {
  const auto installed = Installed("fisherposer-default.fpck");
  if (!installed.empty()) return installed;
  return std::string(FISHERPOSER_SOURCE_DIR) + "/model/weights/fisherposer-default.fpck";
}

std::string DefaultViewerRoot() {
  const auto installed = Installed("viewer");
  return installed.empty() ? FISHERPOSER_VIEWER_DIR : installed;
}

std::string DefaultReplayData() {
  const auto installed = Installed("data");
  return installed.empty() ? std::string(FISHERPOSER_SOURCE_DIR) + "/tests/data" : installed;
}

}  // namespace fisherposer::cli
