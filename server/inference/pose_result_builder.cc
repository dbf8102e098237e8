#include "server/inference/pose_result_builder.h"

#include <cmath>

#include "model/device_convention.h"
#include "model/kinematics_eigen.h"
#include "model/skeleton.h"

namespace fisherposer::server {
namespace {

// Eigen twin of HeadingYaw (model/tracker_features.cc): the heading of the HMD's forward
// axis (-Z) with its tilt about the up axis removed.
float HeadingYaw(const Eigen::Matrix3f& hmd) {
  const Eigen::Vector3f f = -hmd.col(2), u = hmd.col(1);
  return std::atan2(f.x() - f.y() * u.x(), f.z() - f.y() * u.z());
}

Eigen::Matrix3f YawMatrix(float yaw) {
  return Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitY()).toRotationMatrix();
}

const Eigen::Matrix3f& XrFromModel() {
  static const Eigen::Matrix3f m = XrModelWorldTurn().cast<float>();
  return m;
}

}  // namespace

PoseResult BuildPoseResult(const ModelFrame& frame, const PosePrediction& prediction,
                           const XrCalibration& calibration,
                           const ConfidenceThresholds& thresholds) {
  JointRotations local;
  for (int j = 0; j < kBodyJoints; ++j) local[j] = prediction.model_rotations[j];
  local[0] = YawMatrix(HeadingYaw(frame.rotation[kHeadDevice])) * local[0];
  const auto pose = ForwardKinematicsEigen(local, Eigen::Vector3f::Zero());
  // The skeleton hangs from the measured HMD: its own view pose (head joint + eye offset)
  // is put where the HMD is.
  const Eigen::Vector3f eyes =
      pose.positions[kHead] + pose.global_rotations[kHead] * DeviceOffsetInJoint(kHeadDevice).cast<float>();
  const Eigen::Vector3f shift = frame.position[kHeadDevice] - eyes;
  const float inv_scale = static_cast<float>(1.0 / calibration.scale);

  PoseResult r;
  r.model_frame = frame.index;
  r.sample_time_ns = frame.sample_time_ns;
  r.received_ns = frame.received_ns;
  local[0] = XrFromModel() * local[0];
  for (int j = 0; j < kBodyJoints; ++j) {
    r.local_rotations[j] = Eigen::Quaternionf(local[j]).normalized();
    r.joint_positions[j] = XrFromModel() * ((pose.positions[j] + shift) * inv_scale);
  }
  r.root_translation = r.joint_positions[0];
  r.head_position = XrFromModel() * (frame.position[kHeadDevice] * inv_scale);
  r.head_orientation = Eigen::Quaternionf(XrFromModel() * frame.rotation[kHeadDevice]).normalized();
  r.has_confidence = prediction.has_concentration;
  if (r.has_confidence) {
    for (int j = 0; j < kBodyJoints; ++j) {
      auto& c = r.confidence[j];
      const auto& s = prediction.concentration[j];
      c.expected_error_deg = prediction.expected_error_deg[j];
      c.axis_concentration = Eigen::Vector3f(s[1] + s[2], s[0] + s[2], s[0] + s[1]);
      c.flags = ConfidenceFlags(c.expected_error_deg, thresholds);
    }
  }
  return r;
}

}  // namespace fisherposer::server
