#include "server/session/openxr_conversion.h"

namespace fisherposer::server {
namespace {
// The canonical skeleton's head joint height (model/skeleton.cc RestHeadHeight) and an
// assumed ratio of standing head-joint height to stature (not measured here; a session opened
// without a height has it estimated from the standing head instead, see LiveSession).
constexpr double kCanonicalHeadHeight = 1.535;
constexpr double kHeadJointPerStature = 0.90;
}  // namespace

const Eigen::Matrix3d& XrModelWorldTurn() {
  // Function-local, so other translation units may use it during their static initialisation.
  static const Eigen::Matrix3d turn = (Eigen::Matrix3d() << -1, 0, 0, 0, 1, 0, 0, 0, -1).finished();
  return turn;
}

Eigen::Vector3d XrToModelPosition(const Eigen::Vector3d& p) { return XrModelWorldTurn() * p; }
Eigen::Vector3d ModelToXrPosition(const Eigen::Vector3d& p) { return XrModelWorldTurn() * p; }

Eigen::Matrix3d DeviceToJointAxes(TrackerDevice device) {
  Eigen::Matrix3d M;
  switch (device) {
    case kHeadDevice:  // HMD X = -X_head, Y = Y_head, Z = -Z_head
      M = XrModelWorldTurn();
      break;
    case kLeftHandDevice:  // grip X = -Y_wrist, Y = Z_wrist, Z = -X_wrist (columns)
      M << 0, 0, -1, -1, 0, 0, 0, 1, 0;
      break;
    case kRightHandDevice:  // grip X = +Y_wrist, Y = Z_wrist, Z = +X_wrist
      M << 0, 0, 1, 1, 0, 0, 0, 1, 0;
      break;
  }
  return M;
}

// Device origin relative to its joint, in the joint's frame.
static const Eigen::Vector3d kOffsets[3] = {{0.0, 0.09, 0.08}, {0.08, 0.0, 0.0}, {-0.08, 0.0, 0.0}};

void ConvertXrSampleToModel(TrackerSample& s, const XrCalibration& cal) {
  for (int d = 0; d < kNumDevices; ++d) {
    auto& dev = s.devices[d];
    const Eigen::Matrix3d R = XrModelWorldTurn() * dev.orientation.toRotationMatrix() *
                              DeviceToJointAxes(static_cast<TrackerDevice>(d)).transpose();
    const Eigen::Vector3d device_pos = XrToModelPosition(dev.position);
    dev.position = cal.scale * (device_pos - R * kOffsets[d]);
    dev.orientation = Eigen::Quaterniond(R).normalized();
  }
}

void ConvertModelSampleToXr(TrackerSample& s, const XrCalibration& cal) {
  for (int d = 0; d < kNumDevices; ++d) {
    auto& dev = s.devices[d];
    const Eigen::Matrix3d R = dev.orientation.toRotationMatrix();
    const Eigen::Vector3d device_pos = dev.position / cal.scale + R * kOffsets[d];
    dev.position = ModelToXrPosition(device_pos);
    dev.orientation = Eigen::Quaterniond(XrModelWorldTurn().transpose() * R *
                                         DeviceToJointAxes(static_cast<TrackerDevice>(d)))
                          .normalized();
  }
}

XrCalibration CalibrationForHeadJointHeight(double head_joint_height_m) {
  XrCalibration c;
  if (head_joint_height_m > 0.5 && head_joint_height_m < 2.6)
    c.scale = kCanonicalHeadHeight / head_joint_height_m;
  return c;
}

XrCalibration CalibrationForUserHeight(double user_height_m) {
  XrCalibration c;
  if (user_height_m > 0.5 && user_height_m < 2.8)
    c.scale = kCanonicalHeadHeight / (kHeadJointPerStature * user_height_m);
  return c;
}

}  // namespace fisherposer::server
