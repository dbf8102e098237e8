#include "model/weight_interpolation.h"

#include <stdexcept>
#include <string>

namespace fisherposer {
namespace {

// Blends b's tensors into `out` (a copy of a's), name by name; non-floating tensors (counters,
// index tables) must agree, since they cannot be interpolated.
void BlendNamed(const torch::OrderedDict<std::string, torch::Tensor>& out,
                const torch::OrderedDict<std::string, torch::Tensor>& b, double t,
                const char* kind) {
  if (out.size() != b.size())
    throw std::invalid_argument(std::string("the two networks have different ") + kind + " sets");
  for (const auto& item : out) {
    const torch::Tensor* other = b.find(item.key());
    if (other == nullptr)
      throw std::invalid_argument(std::string("no ") + kind + " '" + item.key() +
                                  "' in the second network");
    torch::Tensor value = item.value();
    if (!value.sizes().equals(other->sizes()))
      throw std::invalid_argument(std::string(kind) + " '" + item.key() + "' has different shapes");
    if (value.is_floating_point()) {
      value.lerp_(*other, t);
    } else if (!torch::equal(value, *other)) {
      throw std::invalid_argument(std::string(kind) + " '" + item.key() +
                                  "' differs and cannot be interpolated");
    }
  }
}

}  // namespace

FisherPoserNetwork InterpolateWeights(const FisherPoserNetwork& a, const FisherPoserNetwork& b,
                                      double t) {
  if (!(t >= 0.0 && t <= 1.0))
    throw std::invalid_argument("interpolation weight must be in [0, 1], got " + std::to_string(t));
  if (!a->config().SameArchitecture(b->config()))
    throw std::invalid_argument(
        "the two networks have different architectures (variant, sizes or model version)");
  FisherPoserNetwork out(a->config());
  torch::NoGradGuard no_grad;
  // Start from a's tensors, then move each toward b's.
  const auto out_params = out->named_parameters(true), a_params = a->named_parameters(true);
  const auto out_buffers = out->named_buffers(true), a_buffers = a->named_buffers(true);
  for (const auto& item : out_params) item.value().copy_(a_params[item.key()]);
  for (const auto& item : out_buffers) item.value().copy_(a_buffers[item.key()]);
  BlendNamed(out_params, b->named_parameters(true), t, "parameter");
  BlendNamed(out_buffers, b->named_buffers(true), t, "buffer");
  out->eval();
  return out;
}

}  // namespace fisherposer
