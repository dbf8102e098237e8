// The precision of the network's matrix products at inference. The live step is bound by its
// Linear layers' GEMMs; on CPUs that multiply bfloat16 natively (AVX512-BF16 or AMX: Zen 4,
// Sapphire Rapids and later) oneDNN runs them up to 3x faster in bfloat16 than OpenBLAS in
// float32. Only the wide products drop to bfloat16: their inputs are rounded to it, while the
// heads' last layers (whose outputs are the Matrix-Fisher parameters) and every other op
// (layer norms, softmax, attention over the cache, GELU) stay float32. Training and anything
// with autograd on always use float32. The cost is accuracy: per-frame rounding noise shows as
// jitter (docs/performance.md has the figures), so float32 is the default and bfloat16 a
// capacity option.
#pragma once

#include <string>
#include <unordered_map>

#include <torch/nn.h>

namespace fisherposer {

enum class MatmulPrecision { kFloat32, kBFloat16 };

// "float32", "bfloat16" or "auto" (AutoMatmulPrecision); throws std::invalid_argument else.
MatmulPrecision ParseMatmulPrecision(const std::string& name);
const char* MatmulPrecisionName(MatmulPrecision precision);
// bfloat16 where this CPU has native bfloat16 dot products and LibTorch has oneDNN; else
// float32 (emulated bfloat16 would be slower than float32).
MatmulPrecision AutoMatmulPrecision();
bool CpuHasNativeBFloat16();

// bfloat16 copies of the weights of every wide Linear layer under a module, taken once (the
// weights must not change afterwards: inference only). A module without a copy, or any call
// with autograd on, runs in float32 through the layer itself.
class BFloat16Linears {
 public:
  // Layers with fewer outputs keep float32: the heads' last layers, whose outputs are the
  // Matrix-Fisher parameters themselves (rounded to bfloat16 they jitter), a small share of
  // the products.
  static constexpr int64_t kMinOutputs = 64;
  explicit BFloat16Linears(torch::nn::Module& root);

  // x [..., in] float32 -> [..., out] float32.
  torch::Tensor Linear(torch::nn::LinearImpl& layer, const torch::Tensor& x) const;
  size_t layers() const { return layers_.size(); }

 private:
  struct Weights {
    torch::Tensor weight_t, bias;  // [in,out] contiguous, [out]; bfloat16
  };
  const Weights* Find(const torch::nn::Module* layer) const;
  std::unordered_map<const torch::nn::Module*, Weights> layers_;
};

// The call sites' one switch: through `bf16` when it is set (and autograd is off), else in
// float32, where without autograd one to three rows run as matrix-vector products (OpenBLAS's
// GEMM would pack the whole weight matrix for them).
torch::Tensor ApplyLinear(torch::nn::LinearImpl& layer, const torch::Tensor& x, const BFloat16Linears* bf16);
// A Sequential of Linear and GELU modules (the network's MLPs), each Linear through ApplyLinear.
torch::Tensor ApplyMlp(torch::nn::SequentialImpl& mlp, const torch::Tensor& x, const BFloat16Linears* bf16);

// A float32 product of at most kMaxVectorRows rows runs as matrix-vector products: OpenBLAS's
// GEMM first copies (packs) the whole weight matrix, which with one row to multiply is most
// of a one-session step (docs/performance.md).
constexpr int64_t kMaxVectorRows = 3;
// rows [R,in] x weight [out,in]ᵀ (+ bias [out], may be undefined) -> [R,out], one addmv per
// row; 1 <= R <= kMaxVectorRows, float32 on the CPU.
torch::Tensor VectorRowsProduct(const torch::Tensor& rows, const torch::Tensor& weight, const torch::Tensor& bias);

}  // namespace fisherposer
