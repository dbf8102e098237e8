// Retargeting a source motion onto SMPL-22 through a joint map.
//
// Rest-orientation calibration: the source is posed into the SMPL T-pose once ("source
// T-pose"), top-down: a joint with two or more mapped descendants (pelvis, spine3) gets the
// rotation that best aligns all those bone directions (Kabsch), a joint with one gets the
// smallest extra rotation from its mapped parent's that aligns its bone, a leaf inherits its
// parent's. With Q_j that T-pose rotation (in SMPL's world, after the up-axis change W), the
// SMPL global rotation at each frame is G_j = W G_src(j) W^T Q_j^T, so every mapped bone
// points exactly where the source bone points, whatever the source's zero pose looks like
// (Bandai's is not a T-pose). Unmapped SMPL joints keep a zero local rotation. The root
// translation is scaled by the ratio of total mapped bone lengths, then shifted vertically so
// the lowest foot joint keeps the source's average height above its floor.
#pragma once

#include "model/joint_map.h"
#include "model/smpl_motion.h"
#include "model/source_motion.h"

namespace fisherposer {

struct RetargetReport {
  std::string skeleton;         // joint map used
  double scale = 1.0;           // source units -> metres on the canonical skeleton
  double mean_bone_angle_deg = 0.0;  // fidelity: mean angle between corresponding bones
  double max_bone_angle_deg = 0.0;   // worst frame's mean
  // Same over the bones of unbranched joints (limbs, spine, neck): the branch bones at the
  // pelvis and spine3 also carry the skeletons' different rest geometry (e.g. SMPL's hips sit
  // 53 degrees below the pelvis, Bandai's 18), which no rotation can remove.
  double mean_limb_angle_deg = 0.0;
  int frames = 0;
};

// At the source's frame rate; resample with ResampleMotion. Throws std::invalid_argument
// when the map does not fit the skeleton (missing joints, wrong hierarchy).
SmplMotion Retarget(const SourceMotion& source, const JointMap& map, RetargetReport* report);

}  // namespace fisherposer
