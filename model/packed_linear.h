// Float32 products y = x·Wᵀ + b over a weight matrix packed once, for CPUs with AVX-512F.
// OpenBLAS's GEMM copies (packs) the whole weight matrix into panels on every call; at the
// live step's few rows per product that copy costs about as much as the multiplication
// (docs/performance.md, perf of the daemon's step). Here the weights are stored once in the
// order the kernel reads them: panels of 16 outputs, each input's 16 weights side by side, so
// a step reads every weight once per block of up to 12 rows. Same numbers as the layer's own
// product up to summation order. Inference only: a copy does not follow later changes of the
// weights.
#pragma once

#include <cstdint>
#include <vector>

#include <torch/types.h>

namespace fisherposer {

class PackedLinearWeights {
 public:
  // Whether this CPU runs the kernel (AVX-512F); where not, callers keep the layer's product.
  static bool Supported();
  // weight [out, in] float32 on the CPU (torch::nn::Linear's layout, any strides); bias [out]
  // or undefined.
  PackedLinearWeights(const torch::Tensor& weight, const torch::Tensor& bias);

  // x [..., in] float32 on the CPU -> [..., out] float32. Only where Supported().
  torch::Tensor Apply(const torch::Tensor& x) const;
  int64_t in_features() const { return in_; }
  int64_t out_features() const { return out_; }

 private:
  int64_t in_ = 0, out_ = 0;
  std::vector<float> panels_;  // [ceil(out/16)][in][16], zero beyond `out`
  std::vector<float> bias_;    // [out] or empty
};

}  // namespace fisherposer
