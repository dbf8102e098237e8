#include "model/packed_linear.h"

#include <immintrin.h>
#include <torch/torch.h>

#include <algorithm>
#include <stdexcept>

#include "model/cpu_features.h"

namespace fisherposer {
namespace {

constexpr int64_t kPanel = 16;  // outputs per panel: one 512-bit register of float32

// Rows [0, MR) of y [., N], columns [n0, n0 + 32), from x [., K] and two panels (p1 may be
// null: one panel left). The loops over rows are unrolled so that the 2·MR accumulators stay
// in registers.
template <int MR>
__attribute__((target("avx512f"))) void Block(const float* x, const float* p0, const float* p1, int64_t K,
                                              const float* bias, float* y, int64_t n0, int64_t N) {
  __m512 a0[MR], a1[MR];
  _Pragma("GCC unroll 16") for (int m = 0; m < MR; ++m) {
    a0[m] = _mm512_setzero_ps();
    a1[m] = _mm512_setzero_ps();
  }
  for (int64_t k = 0; k < K; ++k) {
    const __m512 w0 = _mm512_loadu_ps(p0 + k * kPanel);
    const __m512 w1 = p1 ? _mm512_loadu_ps(p1 + k * kPanel) : _mm512_setzero_ps();
    _Pragma("GCC unroll 16") for (int m = 0; m < MR; ++m) {
      const __m512 xv = _mm512_set1_ps(x[m * K + k]);
      a0[m] = _mm512_fmadd_ps(xv, w0, a0[m]);
      a1[m] = _mm512_fmadd_ps(xv, w1, a1[m]);
    }
  }
  const int64_t r0 = std::min<int64_t>(kPanel, N - n0), r1 = std::clamp<int64_t>(N - n0 - kPanel, 0, kPanel);
  const auto mask = [](int64_t r) { return static_cast<__mmask16>(r >= kPanel ? 0xFFFF : (1u << r) - 1u); };
  const __mmask16 k0 = mask(r0), k1 = mask(r1);
  const __m512 b0 = bias ? _mm512_maskz_loadu_ps(k0, bias + n0) : _mm512_setzero_ps();
  const __m512 b1 = bias && r1 > 0 ? _mm512_maskz_loadu_ps(k1, bias + n0 + kPanel) : _mm512_setzero_ps();
  _Pragma("GCC unroll 16") for (int m = 0; m < MR; ++m) {
    _mm512_mask_storeu_ps(y + m * N + n0, k0, _mm512_add_ps(a0[m], b0));
    if (r1 > 0) _mm512_mask_storeu_ps(y + m * N + n0 + kPanel, k1, _mm512_add_ps(a1[m], b1));
  }
}

// y [M, N] = x [M, K] · W + b for the two panels at p0 (and p1), rows in blocks of 12.
void Columns(const float* x, int64_t M, int64_t K, const float* p0, const float* p1, const float* bias, float* y,
             int64_t N, int64_t n0) {
  int64_t m = 0;
  for (; m + 12 <= M; m += 12) Block<12>(x + m * K, p0, p1, K, bias, y + m * N, n0, N);
  const auto rest = [&](auto block, int64_t rows) {
    block(x + m * K, p0, p1, K, bias, y + m * N, n0, N);
    m += rows;
  };
  if (M - m >= 8) rest(Block<8>, 8);
  if (M - m >= 4) rest(Block<4>, 4);
  switch (M - m) {
    case 3: rest(Block<3>, 3); break;
    case 2: rest(Block<2>, 2); break;
    case 1: rest(Block<1>, 1); break;
    default: break;
  }
}

}  // namespace

bool PackedLinearWeights::Supported() { return ThisCpu().Has("avx512f"); }

PackedLinearWeights::PackedLinearWeights(const torch::Tensor& weight, const torch::Tensor& bias) {
  if (weight.dim() != 2 || weight.scalar_type() != torch::kFloat32 || !weight.device().is_cpu())
    throw std::invalid_argument("PackedLinearWeights: weight must be a 2-D float32 CPU tensor");
  out_ = weight.size(0);
  in_ = weight.size(1);
  const auto w = weight.detach().contiguous();
  const float* src = w.data_ptr<float>();
  const int64_t panels = (out_ + kPanel - 1) / kPanel;
  panels_.assign(static_cast<size_t>(panels * in_ * kPanel), 0.0f);
  for (int64_t p = 0; p < panels; ++p)
    for (int64_t j = 0; j < kPanel && p * kPanel + j < out_; ++j)
      for (int64_t k = 0; k < in_; ++k) panels_[static_cast<size_t>((p * in_ + k) * kPanel + j)] = src[(p * kPanel + j) * in_ + k];
  if (bias.defined()) {
    if (bias.numel() != out_) throw std::invalid_argument("PackedLinearWeights: bias must have one value per output");
    const auto b = bias.detach().to(torch::kFloat32).contiguous();
    bias_.assign(b.data_ptr<float>(), b.data_ptr<float>() + out_);
  }
}

torch::Tensor PackedLinearWeights::Apply(const torch::Tensor& x) const {
  if (x.scalar_type() != torch::kFloat32 || !x.device().is_cpu() || x.dim() < 1 || x.size(-1) != in_)
    throw std::invalid_argument("PackedLinearWeights: input must be float32 on the CPU with " + std::to_string(in_) +
                                " features");
  const auto rows = x.reshape({-1, in_}).contiguous();
  const int64_t M = rows.size(0);
  auto y = torch::empty({M, out_});
  const int64_t panels = (out_ + kPanel - 1) / kPanel;
  const float* bias = bias_.empty() ? nullptr : bias_.data();
  for (int64_t p = 0; p < panels; p += 2) {
    const float* p0 = panels_.data() + p * in_ * kPanel;
    const float* p1 = p + 1 < panels ? p0 + in_ * kPanel : nullptr;
    Columns(rows.data_ptr<float>(), M, in_, p0, p1, bias, y.data_ptr<float>(), out_, p * kPanel);
  }
  auto shape = x.sizes().vec();
  shape.back() = out_;
  return y.view(shape);
}

}  // namespace fisherposer
