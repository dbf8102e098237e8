#include "model/kinematics.h"

#include <torch/torch.h>

#include "model/skeleton.h"

namespace fisherposer {

torch::Tensor RestOffsets(torch::TensorOptions options, double scale) {
  auto t = torch::empty({kNumJoints, 3}, torch::kFloat32);
  auto a = t.accessor<float, 2>();
  for (int j = 0; j < kNumJoints; ++j)
    for (int k = 0; k < 3; ++k) a[j][k] = kRestOffsets[j][k];
  return (t * scale).to(options);
}

SkeletonPose ForwardKinematics(const torch::Tensor& local_rotations,
                               const torch::Tensor& root_position, const torch::Tensor& offsets) {
  TORCH_CHECK(local_rotations.dim() >= 3 && local_rotations.size(-3) == kNumJoints,
              "ForwardKinematics: expected [...,22,3,3] rotations, got ", local_rotations.sizes());
  std::vector<torch::Tensor> rot(kNumJoints), pos(kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    const auto R = local_rotations.select(-3, j);
    const auto o = offsets.select(-2, j);
    const int p = kParents[j];
    if (p < 0) {
      rot[j] = R;
      pos[j] = root_position + o;
    } else {
      rot[j] = torch::matmul(rot[p], R);
      pos[j] = pos[p] + torch::matmul(rot[p], o.unsqueeze(-1)).squeeze(-1);
    }
  }
  return {torch::stack(rot, -3), torch::stack(pos, -2)};
}

torch::Tensor GlobalToLocalRotations(const torch::Tensor& global_rotations) {
  std::vector<torch::Tensor> local(kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    const auto G = global_rotations.select(-3, j);
    const int p = kParents[j];
    local[j] = p < 0 ? G : torch::matmul(global_rotations.select(-3, p).transpose(-1, -2), G);
  }
  return torch::stack(local, -3);
}

torch::Tensor AlignToHead(const torch::Tensor& positions, const torch::Tensor& head_position) {
  return positions - positions.select(-2, kHead).unsqueeze(-2) + head_position.unsqueeze(-2);
}

}  // namespace fisherposer
