#include "model/source_motion.h"

namespace fisherposer {

int SourceMotion::FindJoint(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name) return static_cast<int>(i);
  return -1;
}

SourcePose SourceForwardKinematics(const SourceMotion& motion, int frame) {
  const size_t n = motion.joints.size();
  SourcePose pose;
  pose.rotations.resize(n);
  pose.positions.resize(n);
  for (size_t j = 0; j < n; ++j) {
    const int p = motion.joints[j].parent;
    const auto& R = motion.local_rotations[frame][j];
    const auto& t = motion.local_translations[frame][j];
    if (p < 0) {
      pose.rotations[j] = R;
      pose.positions[j] = t;
    } else {
      pose.rotations[j] = pose.rotations[p] * R;
      pose.positions[j] = pose.positions[p] + pose.rotations[p] * t;
    }
  }
  return pose;
}

SourcePose SourceRestPose(const SourceMotion& motion) {
  const size_t n = motion.joints.size();
  SourcePose pose;
  pose.rotations.assign(n, Eigen::Matrix3d::Identity());
  pose.positions.resize(n);
  for (size_t j = 0; j < n; ++j) {
    const int p = motion.joints[j].parent;
    pose.positions[j] = (p < 0 ? Eigen::Vector3d::Zero() : pose.positions[p]) + motion.joints[j].offset;
  }
  return pose;
}

}  // namespace fisherposer
