// The Matrix-Fisher distribution on SO(3): p(R|F) = exp(tr(F^T R)) / c(F) with respect to the
// normalised Haar measure (reference §4). Batched over leading dimensions.
#pragma once

#include <cstdint>

#include <torch/types.h>

namespace fisherposer {

// log c(diag(s)) for s [...,3]; differentiable with the exact gradient (custom backward).
torch::Tensor MatrixFisherLogNormalizerOfS(const torch::Tensor& s);
// log c(F) for F [...,3,3]; its gradient is E_F[R], so no SVD backward is ever needed.
torch::Tensor MatrixFisherLogNormalizer(const torch::Tensor& F);
// Mode U_p V_p^T.
torch::Tensor MatrixFisherMode(const torch::Tensor& F);
// E[R] = U_p diag(d log c / d s) V_p^T.
torch::Tensor MatrixFisherExpectedRotation(const torch::Tensor& F);
// Negative log-likelihood -tr(F^T R) + log c(F), [...].
torch::Tensor MatrixFisherNll(const torch::Tensor& F, const torch::Tensor& R);
// Same, for the factored F = mode * diag(concentration) the network produces.
torch::Tensor MatrixFisherNllFactored(const torch::Tensor& mode, const torch::Tensor& concentration,
                                      const torch::Tensor& R);
// n samples per distribution: [n, ..., 3, 3]. Bingham rejection sampling with an angular
// central Gaussian envelope (Kent, Ganeiber & Mardia 2013), exact at any concentration.
torch::Tensor SampleMatrixFisher(const torch::Tensor& F, int64_t n, uint64_t seed);

// What a user reads per joint.
struct MatrixFisherConfidence {
  // arccos of the expected cosine of the angle between R and the mode, in degrees: 0 for a
  // certain joint, 120 for a uniform one.
  torch::Tensor expected_error_deg;  // [...]
  // Concentration of rotations about each principal axis (s_j + s_k for axis i); the angle
  // about that axis has standard deviation ~ 1/sqrt(kappa_i) rad when kappa_i is large.
  torch::Tensor axis_concentration;  // [...,3]
};
MatrixFisherConfidence SummarizeMatrixFisher(const torch::Tensor& F);
// For the factored form (avoids an SVD): concentration [...,3] are the diag entries.
MatrixFisherConfidence SummarizeConcentration(const torch::Tensor& concentration);

}  // namespace fisherposer
