#include "model/tracker_synthesis.h"

#include <torch/torch.h>

#include <cmath>

#include "model/kinematics.h"
#include "model/rotations.h"
#include "model/skeleton.h"

namespace fisherposer {

TrackerSignals SynthesizeTrackers(const torch::Tensor& world_local_rotations,
                                  const torch::Tensor& root_positions, double scale) {
  const auto pose = ForwardKinematics(world_local_rotations, root_positions,
                                      RestOffsets(world_local_rotations.options(), scale));
  const auto idx = torch::tensor({kHead, kLeftWrist, kRightWrist}, torch::kLong)
                       .to(world_local_rotations.device());
  return {pose.positions.index_select(-2, idx), pose.global_rotations.index_select(-3, idx)};
}

ProceduralMotion ProceduralWalk(int64_t frames, double fps, double phase) {
  const auto t = torch::arange(frames, torch::kFloat64) / fps;
  const double stride_hz = 0.9, turn_rate = 0.25, speed = 1.1;  // Hz, rad/s, m/s
  const auto w = 2 * M_PI * stride_hz * t + phase;
  auto aa = torch::zeros({frames, kNumJoints, 3}, torch::kFloat64);
  auto set = [&](int joint, int axis, const torch::Tensor& v) { aa.select(1, joint).select(1, axis).copy_(v); };
  const auto yaw = turn_rate * t + phase;
  set(kPelvis, 1, yaw);
  set(kLeftHip, 0, -0.45 * torch::sin(w));
  set(kRightHip, 0, 0.45 * torch::sin(w));
  set(kLeftKnee, 0, 0.55 * (1 + torch::cos(w)) / 2);
  set(kRightKnee, 0, 0.55 * (1 - torch::cos(w)) / 2);
  set(kSpine2, 1, 0.08 * torch::sin(w));
  set(kLeftShoulder, 2, torch::full_like(t, -1.2));  // arms down from the T-pose
  set(kRightShoulder, 2, torch::full_like(t, 1.2));
  set(kLeftShoulder, 0, 0.35 * torch::sin(w));
  set(kRightShoulder, 0, -0.35 * torch::sin(w));
  set(kLeftElbow, 1, torch::full_like(t, 0.3));
  set(kRightElbow, 1, torch::full_like(t, -0.3));
  set(kHead, 0, 0.1 * torch::sin(0.5 * w));
  ProceduralMotion m;
  m.world_local_rotations = AxisAngleToMatrix(aa).to(torch::kFloat32);
  // Walk along the heading: integrate the facing direction.
  const auto dx = speed / fps * torch::sin(yaw), dz = speed / fps * torch::cos(yaw);
  const auto bob = 0.02 * torch::cos(2 * w);
  m.root_positions =
      torch::stack({torch::cumsum(dx, 0), kRestPelvisHeight + bob, torch::cumsum(dz, 0)}, -1)
          .to(torch::kFloat32);
  return m;
}

}  // namespace fisherposer
