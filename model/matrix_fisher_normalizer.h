// The Matrix-Fisher normalising constant c(S) on SO(3) and its gradient, in double precision,
// accurate from S = 0 to concentrations in the tens of thousands (reference §4).
#pragma once

#include <array>

#include <torch/types.h>

namespace fisherposer {

struct LogNormalizerValue {
  double log_c = 0.0;
  // d log c / d s_i. For proper singular values this is diag of U^T E[R] V.
  std::array<double, 3> grad{};
};

// log c(diag(s)) for any real s (need not be sorted or proper: c is invariant under
// sign flips of two entries and under permutations, which this function applies).
LogNormalizerValue MatrixFisherLogNormalizer(const std::array<double, 3>& s);

// Batched version: s [...,3] (any float dtype, CPU or not) -> (log c [...], grad [...,3]),
// both float64 on the CPU. Runs in parallel over elements.
std::pair<torch::Tensor, torch::Tensor> MatrixFisherLogNormalizerBatch(const torch::Tensor& s);

// Scaled modified Bessel functions exp(-|x|) I0(x) and exp(-|x|) I1(x).
double BesselI0e(double x);
double BesselI1e(double x);

}  // namespace fisherposer
