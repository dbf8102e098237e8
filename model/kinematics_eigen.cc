#include "model/kinematics_eigen.h"

namespace fisherposer {

EigenSkeletonPose ForwardKinematicsEigen(const JointRotations& local,
                                         const Eigen::Vector3f& root_position, float scale) {
  EigenSkeletonPose out;
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3f offset =
        scale * Eigen::Vector3f(kRestOffsets[j][0], kRestOffsets[j][1], kRestOffsets[j][2]);
    const int p = kParents[j];
    if (p < 0) {
      out.global_rotations[j] = local[j];
      out.positions[j] = root_position + offset;
    } else {
      out.global_rotations[j] = out.global_rotations[p] * local[j];
      out.positions[j] = out.positions[p] + out.global_rotations[p] * offset;
    }
  }
  return out;
}

}  // namespace fisherposer
