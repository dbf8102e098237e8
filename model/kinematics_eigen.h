// Light forward kinematics for the server (no LibTorch): one skeleton at a time.
#pragma once

#include <array>

#include <Eigen/Geometry>

#include "model/skeleton.h"

namespace fisherposer {

using JointRotations = std::array<Eigen::Matrix3f, kNumJoints>;
using JointPositions = std::array<Eigen::Vector3f, kNumJoints>;

struct EigenSkeletonPose {
  JointRotations global_rotations;
  JointPositions positions;
};

// local[0] is the global root orientation; root_position is the pelvis; offsets scaled by
// `scale`.
EigenSkeletonPose ForwardKinematicsEigen(const JointRotations& local,
                                         const Eigen::Vector3f& root_position, float scale = 1.0f);

}  // namespace fisherposer
