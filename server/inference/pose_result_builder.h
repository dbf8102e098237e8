// From a prediction in the model's frame to the pose the daemon publishes: root orientation
// turned from the frame's heading-normalised frame into the world (Yaw_t R0), forward
// kinematics on the canonical skeleton, head alignment to the measured head joint (as eval
// computes positions), then the OpenXR convention at the user's own scale.
#pragma once

#include <string>

#include "server/publish/pose_result.h"
#include "server/session/model_window.h"
#include "server/session/openxr_conversion.h"

namespace fisherposer::server {

PoseResult BuildPoseResult(const ModelFrame& frame, const PosePrediction& prediction,
                           const XrCalibration& calibration,
                           const ConfidenceThresholds& thresholds = {});

}  // namespace fisherposer::server
