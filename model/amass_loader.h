// AMASS .npz reader (SMPL-H poses): `poses` [F,156] axis-angle (root + 21 body joints first),
// `trans` [F,3], `mocap_framerate`; Z-up world. The arrays come from model/amass_arrays.h.
#pragma once

#include <string>

#include "model/bvh_loader.h"  // MotionFileError
#include "model/smpl_motion.h"

namespace fisherposer {

// At the file's frame rate, in our Y-up world; the pelvis is placed at trans + the rest
// pelvis offset of the SMPL neutral template. Throws MotionFileError naming the field.
SmplMotion LoadAmassNpz(const std::string& path);

}  // namespace fisherposer
