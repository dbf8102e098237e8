// Training-time variations of a motion that are still real motion: the left/right mirror
// image and a time warp (the same motion played faster or slower).
#pragma once

#include "model/smpl_motion.h"

namespace fisherposer {

// The left/right counterpart of an SMPL joint (the joint itself for torso joints).
int MirrorJoint(int joint);

// Mirror about the body's sagittal plane (x -> -x): left and right joints swap, every local
// rotation R becomes S R S with S = diag(-1, 1, 1). Exact on the symmetric canonical skeleton.
SmplMotion MirrorMotion(const SmplMotion& motion);

// The motion played `speed` times as fast (0.8 = slower), resampled back to its own rate.
SmplMotion TimeWarpMotion(const SmplMotion& motion, double speed);

}  // namespace fisherposer
