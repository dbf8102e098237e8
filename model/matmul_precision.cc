#include "model/matmul_precision.h"

#include <ATen/Context.h>
#include <torch/torch.h>

#include <fstream>
#include <stdexcept>

namespace fisherposer {

MatmulPrecision ParseMatmulPrecision(const std::string& name) {
  if (name == "float32") return MatmulPrecision::kFloat32;
  if (name == "bfloat16") return MatmulPrecision::kBFloat16;
  if (name == "auto") return AutoMatmulPrecision();
  throw std::invalid_argument("matmul precision must be auto, float32 or bfloat16, got '" + name + "'");
}

const char* MatmulPrecisionName(MatmulPrecision precision) {
  return precision == MatmulPrecision::kBFloat16 ? "bfloat16" : "float32";
}

bool CpuHasNativeBFloat16() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line)) {
    if (line.rfind("flags", 0) != 0) continue;
    line += ' ';
    return line.find(" avx512_bf16 ") != std::string::npos || line.find(" amx_bf16 ") != std::string::npos;
  }
  return false;
}

MatmulPrecision AutoMatmulPrecision() {
  return at::hasMKLDNN() && CpuHasNativeBFloat16() ? MatmulPrecision::kBFloat16 : MatmulPrecision::kFloat32;
}

BFloat16Linears::BFloat16Linears(torch::nn::Module& root) {
  torch::NoGradGuard no_grad;
  for (const auto& module : root.modules(/*include_self=*/true)) {
    const auto* linear = dynamic_cast<const torch::nn::LinearImpl*>(module.get());
    if (!linear) continue;
    if (linear->weight.size(0) < kMinOutputs) continue;
    Weights w;
    w.weight_t = linear->weight.detach().t().contiguous().to(torch::kBFloat16);
    w.bias = linear->bias.defined() ? linear->bias.detach().to(torch::kBFloat16) : torch::Tensor();
    layers_[linear] = std::move(w);
  }
}

const BFloat16Linears::Weights* BFloat16Linears::Find(const torch::nn::Module* layer) const {
  if (torch::GradMode::is_enabled()) return nullptr;
  const auto it = layers_.find(layer);
  return it == layers_.end() ? nullptr : &it->second;
}

torch::Tensor BFloat16Linears::Linear(torch::nn::LinearImpl& layer, const torch::Tensor& x) const {
  const auto* w = Find(&layer);
  if (!w) return layer.forward(x);
  auto rows = x.reshape({-1, x.size(-1)}).to(torch::kBFloat16);
  auto y = w->bias.defined() ? torch::addmm(w->bias, rows, w->weight_t) : torch::mm(rows, w->weight_t);
  auto shape = x.sizes().vec();
  shape.back() = w->weight_t.size(1);
  return y.to(torch::kFloat32).view(shape);
}

torch::Tensor BFloat16Linears::Mlp(torch::nn::SequentialImpl& mlp, const torch::Tensor& x) const {
  auto h = x;
  for (const auto& m : mlp.children()) {
    if (auto* linear = dynamic_cast<torch::nn::LinearImpl*>(m.get()))
      h = Linear(*linear, h);
    else if (dynamic_cast<torch::nn::GELUImpl*>(m.get()))
      h = torch::gelu(h);
    else
      throw std::logic_error("BFloat16Linears::Mlp: only Linear and GELU layers, got " + m->name());
  }
  return h;
}

torch::Tensor ApplyLinear(torch::nn::LinearImpl& layer, const torch::Tensor& x, const BFloat16Linears* bf16) {
  return bf16 ? bf16->Linear(layer, x) : layer.forward(x);
}

torch::Tensor ApplyMlp(torch::nn::SequentialImpl& mlp, const torch::Tensor& x, const BFloat16Linears* bf16) {
  return bf16 ? bf16->Mlp(mlp, x) : mlp.forward(x);
}

}  // namespace fisherposer
