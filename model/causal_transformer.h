// Causal Transformer encoder (post-norm, as PyTorch's nn.TransformerEncoderLayer with GELU).
// Written out instead of using torch::nn::TransformerEncoder so the live path can compute the
// last layer for the newest frame only.
#pragma once

#include <torch/nn.h>

namespace fisherposer {

struct CausalEncoderLayerImpl : torch::nn::Module {
  CausalEncoderLayerImpl(int model_dim, int num_heads, int feedforward_dim, double dropout);

  // x [B,T,D] -> [B,T,D]; frame t attends to frames <= t.
  torch::Tensor forward(const torch::Tensor& x);
  // Only the frame at last_index[b] (keys <= last_index[b]) -> [B,D].
  torch::Tensor ForwardAt(const torch::Tensor& x, const torch::Tensor& last_index);

  int num_heads;
  torch::nn::Linear in_proj{nullptr}, out_proj{nullptr}, linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  torch::nn::Dropout attn_dropout{nullptr}, dropout1{nullptr}, dropout2{nullptr},
      ff_dropout{nullptr};

 private:
  torch::Tensor Attend(const torch::Tensor& q_in, const torch::Tensor& kv_in,
                       const torch::Tensor& mask);
  torch::Tensor FeedForwardBlock(const torch::Tensor& x);
};
TORCH_MODULE(CausalEncoderLayer);

struct CausalTransformerImpl : torch::nn::Module {
  CausalTransformerImpl(int num_layers, int model_dim, int num_heads, int feedforward_dim,
                        double dropout);
  torch::Tensor forward(const torch::Tensor& x);  // [B,T,D] -> [B,T,D]
  // Output at frame lengths[b]-1 of each (left-aligned, right-padded) window -> [B,D].
  torch::Tensor ForwardLast(const torch::Tensor& x, const torch::Tensor& lengths);

  torch::nn::ModuleList layers;
};
TORCH_MODULE(CausalTransformer);

// Sinusoidal positional encoding [T,D] (sin on even, cos on odd channels).
torch::Tensor SinusoidalEncoding(int64_t length, int64_t dim, torch::TensorOptions options);

}  // namespace fisherposer
