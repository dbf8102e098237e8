#include "client/cli/command.h"

namespace fisherposer::cli {

// The shipped model lives in the source tree (model/weights/); the build records where.
std::string DefaultModelPath() {
  return std::string(FISHERPOSER_SOURCE_DIR) + "/model/weights/fisherposer-default.fpck";
}

// The web viewer's files as the build assembled them (client/web-viewer -> build/share/viewer).
std::string DefaultViewerRoot() { return FISHERPOSER_VIEWER_DIR; }

}  // namespace fisherposer::cli
