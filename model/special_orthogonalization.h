// Projection of a 3x3 matrix onto SO(3) (the special orthogonal Procrustes solution
// U diag(1,1,det UV^T) V^T), with a backward pass that stays finite when singular values
// coincide (LibTorch's SVD backward does not: the network starts with M ~ I).
#pragma once

#include <torch/types.h>

namespace fisherposer {

struct ProperSvd {
  torch::Tensor U;  // [...,3,3], det +1
  torch::Tensor S;  // [...,3], s1 >= s2 >= |s3|
  torch::Tensor V;  // [...,3,3], det +1; M = U diag(S) V^T
};

// Proper SVD (reference §4). No gradient flows through it.
ProperSvd ComputeProperSvd(const torch::Tensor& M);

// Nearest rotation to M (Frobenius), differentiable. [...,3,3] -> [...,3,3]. Where nothing
// needs its gradient (M without requires_grad, or grad mode off) and M is on the CPU, by a
// Newton iteration for the polar factor, falling back to the SVD (same result to ~1e-12).
torch::Tensor SpecialOrthogonalize(const torch::Tensor& M);

}  // namespace fisherposer
