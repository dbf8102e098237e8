// Batched rotation conversions in LibTorch. Every function takes tensors whose leading
// dimensions are arbitrary batch dimensions. Quaternions are (w, x, y, z); matrices act on
// column vectors; axis-angle is the rotation vector (axis * angle, radians).
#pragma once

#include <torch/types.h>

namespace fisherposer {

torch::Tensor QuaternionToMatrix(const torch::Tensor& q);  // [...,4] -> [...,3,3] (normalises q)
torch::Tensor MatrixToQuaternion(const torch::Tensor& R);  // [...,3,3] -> [...,4], w >= 0
torch::Tensor AxisAngleToMatrix(const torch::Tensor& aa);  // [...,3] -> [...,3,3]
torch::Tensor MatrixToAxisAngle(const torch::Tensor& R);   // [...,3,3] -> [...,3], angle in [0,pi]
torch::Tensor QuaternionToAxisAngle(const torch::Tensor& q);
// 6D representation (Zhou et al. 2019): the first two columns of R, as [c0, c1].
torch::Tensor Rotation6dToMatrix(const torch::Tensor& r6);  // [...,6] -> [...,3,3]
torch::Tensor MatrixToRotation6d(const torch::Tensor& R);   // [...,3,3] -> [...,6]
// Angle of R1^T R2 in radians, numerically stable near 0 and pi.
torch::Tensor GeodesicDistance(const torch::Tensor& R1, const torch::Tensor& R2);
// Rotation about +Y by `angle` radians; [...] -> [...,3,3].
torch::Tensor YawToMatrix(const torch::Tensor& angle);
// Skew-symmetric matrix of a 3-vector and its inverse.
torch::Tensor Hat(const torch::Tensor& v);
torch::Tensor Vee(const torch::Tensor& S);

}  // namespace fisherposer
