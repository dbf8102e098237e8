// Writes an SMPL-22 motion as BVH (centimetres, Y up, ZYX Euler channels) so a person can
// open a retargeted or predicted clip in Blender.
#pragma once

#include <string>

#include "model/smpl_motion.h"

namespace fisherposer {

std::string SmplMotionToBvh(const SmplMotion& motion);
void WriteBvh(const std::string& path, const SmplMotion& motion);

}  // namespace fisherposer
