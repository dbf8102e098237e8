// Batched, differentiable forward kinematics of the SMPL-22 skeleton in LibTorch.
#pragma once

#include <torch/types.h>

namespace fisherposer {

struct SkeletonPose {
  torch::Tensor global_rotations;  // [...,22,3,3]
  torch::Tensor positions;         // [...,22,3]
};

// Rest offsets [22,3] (kRestOffsets), scaled by `scale` (e.g. user height / rest height).
torch::Tensor RestOffsets(torch::TensorOptions options = {}, double scale = 1.0);

// local_rotations [...,22,3,3] (joint 0 = global root orientation), root_position [...,3]
// (pelvis), offsets [22,3] or [...,22,3].
SkeletonPose ForwardKinematics(const torch::Tensor& local_rotations,
                               const torch::Tensor& root_position, const torch::Tensor& offsets);

// Inverse of the rotation part: global [...,22,3,3] -> local [...,22,3,3].
torch::Tensor GlobalToLocalRotations(const torch::Tensor& global_rotations);

// Translates positions [...,22,3] so the head joint lands on head_position [...,3] (the
// peers' "head alignment": root translation is not predicted).
torch::Tensor AlignToHead(const torch::Tensor& positions, const torch::Tensor& head_position);

}  // namespace fisherposer
