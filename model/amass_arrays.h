// The arrays of an AMASS .npz, read and checked (no LibTorch: the fuzz target uses it):
// `poses` [F, >=66] axis-angle (root + 21 body joints first), `trans` [F, 3],
// `mocap_framerate` (or `mocap_frame_rate`) > 0. model/amass_loader.h turns them into a motion.
#pragma once

#include <string>

#include "model/npz_archive.h"

namespace fisherposer {

struct AmassArrays {
  NpyArray poses, trans;
  double fps = 0.0;
  int64_t frames() const { return poses.shape.empty() ? 0 : poses.shape[0]; }
};

// Throws MotionFileError naming the missing or malformed field.
AmassArrays ReadAmassArrays(const NpzArchive& npz, const std::string& path);

}  // namespace fisherposer
