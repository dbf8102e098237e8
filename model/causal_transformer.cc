#include "model/causal_transformer.h"

#include <cmath>

namespace fisherposer {

CausalEncoderLayerImpl::CausalEncoderLayerImpl(int model_dim, int heads, int feedforward_dim,
                                               double dropout)
    : num_heads(heads) {
  in_proj = register_module("in_proj", torch::nn::Linear(model_dim, 3 * model_dim));
  out_proj = register_module("out_proj", torch::nn::Linear(model_dim, model_dim));
  linear1 = register_module("linear1", torch::nn::Linear(model_dim, feedforward_dim));
  linear2 = register_module("linear2", torch::nn::Linear(feedforward_dim, model_dim));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({model_dim})));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({model_dim})));
  attn_dropout = register_module("attn_dropout", torch::nn::Dropout(dropout));
  dropout1 = register_module("dropout1", torch::nn::Dropout(dropout));
  dropout2 = register_module("dropout2", torch::nn::Dropout(dropout));
  ff_dropout = register_module("ff_dropout", torch::nn::Dropout(dropout));
}

// q_in [B,Tq,D], kv_in [B,Tk,D], mask broadcastable to [B,1,Tq,Tk] (true = may attend).
torch::Tensor CausalEncoderLayerImpl::Attend(const torch::Tensor& q_in, const torch::Tensor& kv_in,
                                             const torch::Tensor& mask) {
  const int64_t D = q_in.size(-1), dh = D / num_heads;
  const auto& W = in_proj->weight;
  const auto& b = in_proj->bias;
  const auto q = torch::nn::functional::linear(q_in, W.narrow(0, 0, D), b.narrow(0, 0, D));
  const auto kv = torch::nn::functional::linear(kv_in, W.narrow(0, D, 2 * D), b.narrow(0, D, 2 * D));
  auto split = [&](const torch::Tensor& t) {  // [B,T,D] -> [B,H,T,dh]
    return t.unflatten(-1, {num_heads, dh}).transpose(1, 2);
  };
  const auto Q = split(q), K = split(kv.narrow(-1, 0, D)), V = split(kv.narrow(-1, D, D));
  auto scores = torch::matmul(Q, K.transpose(-1, -2)) / std::sqrt(static_cast<double>(dh));
  scores = scores.masked_fill(mask.logical_not(), -std::numeric_limits<float>::infinity());
  const auto attn = attn_dropout(torch::softmax(scores, -1));
  const auto out = torch::matmul(attn, V).transpose(1, 2).flatten(-2);  // [B,Tq,D]
  return out_proj(out);
}

torch::Tensor CausalEncoderLayerImpl::FeedForwardBlock(const torch::Tensor& x) {
  return linear2(ff_dropout(torch::gelu(linear1(x))));
}

torch::Tensor CausalEncoderLayerImpl::forward(const torch::Tensor& x) {
  const int64_t T = x.size(1);
  const auto causal = torch::ones({T, T}, x.options().dtype(torch::kBool)).tril();
  auto h = norm1(x + dropout1(Attend(x, x, causal)));
  return norm2(h + dropout2(FeedForwardBlock(h)));
}

torch::Tensor CausalEncoderLayerImpl::ForwardAt(const torch::Tensor& x,
                                                const torch::Tensor& last_index) {
  const int64_t B = x.size(0), T = x.size(1), D = x.size(2);
  const auto idx = last_index.to(torch::kLong).view({B, 1, 1}).expand({B, 1, D});
  const auto q = x.gather(1, idx);  // [B,1,D]
  const auto keys_ok = torch::arange(T, last_index.options().dtype(torch::kLong)).view({1, T}) <=
                       last_index.to(torch::kLong).view({B, 1});
  const auto mask = keys_ok.view({B, 1, 1, T});
  auto h = norm1(q + dropout1(Attend(q, x, mask)));
  return norm2(h + dropout2(FeedForwardBlock(h))).squeeze(1);
}

CausalTransformerImpl::CausalTransformerImpl(int num_layers, int model_dim, int num_heads,
                                             int feedforward_dim, double dropout) {
  layers = register_module("layers", torch::nn::ModuleList());
  for (int i = 0; i < num_layers; ++i)
    layers->push_back(CausalEncoderLayer(model_dim, num_heads, feedforward_dim, dropout));
}

torch::Tensor CausalTransformerImpl::forward(const torch::Tensor& x) {
  auto h = x;
  for (const auto& layer : *layers) h = layer->as<CausalEncoderLayer>()->forward(h);
  return h;
}

torch::Tensor CausalTransformerImpl::ForwardLast(const torch::Tensor& x,
                                                 const torch::Tensor& lengths) {
  // Frames past a window's length are padding; causality keeps them out of real frames.
  auto h = x;
  const auto n = layers->size();
  for (size_t i = 0; i + 1 < n; ++i) h = layers[i]->as<CausalEncoderLayer>()->forward(h);
  return layers[n - 1]->as<CausalEncoderLayer>()->ForwardAt(h, lengths - 1);
}

torch::Tensor SinusoidalEncoding(int64_t length, int64_t dim, torch::TensorOptions options) {
  const auto pos = torch::arange(length, torch::kFloat64).unsqueeze(1);
  const auto i = torch::arange(0, dim, 2, torch::kFloat64);
  const auto div = torch::exp(i * (-std::log(10000.0) / static_cast<double>(dim)));
  auto pe = torch::zeros({length, dim}, torch::kFloat64);
  pe.index_put_({torch::indexing::Slice(), torch::indexing::Slice(0, torch::indexing::None, 2)},
                torch::sin(pos * div));
  pe.index_put_({torch::indexing::Slice(), torch::indexing::Slice(1, torch::indexing::None, 2)},
                torch::cos(pos * div));
  return pe.to(options);
}

}  // namespace fisherposer
