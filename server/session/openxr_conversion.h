// From OpenXR poses (right-handed, +Y up, -Z forward, metres; the HMD's view pose and the
// controllers' grip poses) to the model's tracker convention (SMPL world: +Y up, the body
// faces +Z; trackers at the head and wrist joints with those joints' orientations), and
// back for outputs.
//
// Fixed device offsets (the inverse of ApplyTrackerRealism's): the head joint sits 9 cm below
// and 8 cm behind the eyes; each wrist 8 cm from the grip toward the elbow. Axes, per the
// OpenXR spec: HMD +X right, -Z forward; grip -Z along the curled fingers, +X normal to the
// palm (away from it for the left hand, into it for the right). SMPL wrists: +X toward the
// fingers of the left hand (-X right), palms face -Y in the T-pose.
#pragma once

#include <Eigen/Geometry>

#include "server/session/tracker_sample.h"

namespace fisherposer::server {

struct XrCalibration {
  // Canonical head-joint height / the user's (1 = no scaling); positions are scaled about
  // the floor origin so the network sees a body of its training size.
  double scale = 1.0;
};

// World: rotation by pi about +Y (OpenXR -Z forward -> SMPL +Z forward); its own inverse.
const Eigen::Matrix3d& XrModelWorldTurn();
Eigen::Vector3d XrToModelPosition(const Eigen::Vector3d& p);
Eigen::Vector3d ModelToXrPosition(const Eigen::Vector3d& p);

// A sample whose device poses are OpenXR HMD/grip poses -> the model convention, in place.
void ConvertXrSampleToModel(TrackerSample& sample, const XrCalibration& calibration);

// The inverse: model-convention joint poses -> the OpenXR device poses that produce them
// (the replay adapter and the tests build client input with it).
void ConvertModelSampleToXr(TrackerSample& sample, const XrCalibration& calibration);

// The device-to-joint rotation R_joint = R_device * M^T for each device (M's columns are the
// device axes in the joint's frame).
Eigen::Matrix3d DeviceToJointAxes(TrackerDevice device);

// Calibration from the user's height (m): 0 or unknown -> scale 1.
XrCalibration CalibrationForUserHeight(double user_height_m);
// Calibration from the measured standing head-joint height (m, unscaled model convention):
// the estimate used when the user's height is not given. Implausible heights -> scale 1.
XrCalibration CalibrationForHeadJointHeight(double head_joint_height_m);

}  // namespace fisherposer::server
