// The device convention, defined once (reference §6): what an OpenXR runtime reports for a
// body, in the model's world (SMPL's: +Y up, metres, the rest body faces +Z, +X its left).
//
//   HMD   the view pose: between the eyes (9 cm above and 8 cm in front of the head joint),
//         +X right, +Y up, -Z forward out of the face: level when the head looks level.
//   grip  OpenXR's grip pose: origin in the palm centroid (7 cm from the wrist toward the
//         fingers, 3 cm to the palm side); +X normal to the palm (away from the palm for the
//         left hand, into it for the right); -Z through the tube the closed fingers form,
//         little finger to thumb; +Y = Z x X. Arms hanging, palms to the thighs: both grips'
//         -Z point forward and +X to the user's right.
//
// In the SMPL convention (docs/training.md) the head frame is +X left, +Y up, +Z forward;
// the wrists' +X runs along the left hand's fingers (-X for the right hand), palms face -Y,
// and the thumbs point +Z in the T-pose. A device pose is its joint's pose times a fixed
// rotation M (device axes as columns in the joint frame) and a fixed offset. The network sees
// device poses; OpenXR's stage space differs from the model world only by a half turn about
// +Y (the body faces -Z there), see server/session/openxr_conversion.h.
#pragma once

#include <array>

#include <Eigen/Geometry>

namespace fisherposer {

// Devices in tracker order: HMD, left controller, right controller.
inline constexpr int kNumDevicePoses = 3;

struct DevicePose {
  Eigen::Matrix3d rotation;
  Eigen::Vector3d position;
};

// Device axes in the joint frame (columns) and the device origin in the joint frame.
const Eigen::Matrix3d& DeviceAxesInJoint(int device);
const Eigen::Vector3d& DeviceOffsetInJoint(int device);

// The device pose a body joint pose produces, and back.
DevicePose DeviceFromJoint(int device, const Eigen::Matrix3d& joint_rotation,
                           const Eigen::Vector3d& joint_position);
DevicePose JointFromDevice(int device, const DevicePose& device_pose);

}  // namespace fisherposer
