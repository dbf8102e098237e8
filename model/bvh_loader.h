// BVH reader: any channel order, per-joint channel counts (3 or 6, or position-only), End
// Sites, any units and up axis (those are the joint map's business).
#pragma once

#include <stdexcept>
#include <string>

#include "model/source_motion.h"

namespace fisherposer {

class MotionFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Throws MotionFileError "<path>:<line>: <what>" for malformed files.
SourceMotion LoadBvh(const std::string& path);
SourceMotion ParseBvh(const std::string& text, const std::string& path_for_messages);

}  // namespace fisherposer
