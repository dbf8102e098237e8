// From a prediction in the model's frame to the pose the daemon publishes: the anchored
// solve's input (root orientation turned from the frame's heading-normalised frame into the
// world, Yaw_t R0, and the measured devices); the body pose, refined by the session's solver
// or only head-aligned (model/anchored_solve.h, as `eval` computes it); then the OpenXR
// convention at the user's own scale.
#pragma once

#include <string>

#include "model/anchored_solve.h"
#include "server/publish/pose_result.h"
#include "server/session/model_window.h"
#include "server/session/openxr_conversion.h"

namespace fisherposer::server {

AnchoredSolveInput SolveInputFor(const ModelFrame& frame, const PosePrediction& prediction);

// The body pose of a frame: refined by `solver` (the session's) when given, else the
// network's pose with its eyes at the HMD.
AnchoredPose SolveBody(const ModelFrame& frame, const PosePrediction& prediction,
                       AnchoredSolver* solver);

// `body` comes from SolveBody; its confidence is the posterior's (the network's when unrefined).
PoseResult BuildPoseResult(const ModelFrame& frame, const PosePrediction& prediction,
                           const AnchoredPose& body, const XrCalibration& calibration,
                           const ConfidenceThresholds& thresholds = {});

// What the session feeds back as the next frame's pose history: the network's prediction, or
// with feed_refined_history the refined rotations in the frame's model frame.
PosePrediction HistoryFor(const ModelFrame& frame, const PosePrediction& prediction,
                          const AnchoredPose& body, const AnchoredSolveSettings& settings);

}  // namespace fisherposer::server
