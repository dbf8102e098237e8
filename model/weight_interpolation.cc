#include "model/weight_interpolation.h"

#include <stdexcept>
#include <string>

namespace fisherposer {
namespace {

// Sets each of `out`'s tensors to (1 - t) * a + t * b, name by name; non-floating tensors
// (counters, index tables) must agree, since they cannot be interpolated.
void BlendNamed(const torch::OrderedDict<std::string, torch::Tensor>& out,
                const torch::OrderedDict<std::string, torch::Tensor>& a,
                const torch::OrderedDict<std::string, torch::Tensor>& b, double t,
                const char* kind) {
  if (out.size() != a.size() || out.size() != b.size())
    throw std::invalid_argument(std::string("the two networks have different ") + kind + " sets");
  for (const auto& item : out) {
    const torch::Tensor *from = a.find(item.key()), *to = b.find(item.key());
    if (from == nullptr || to == nullptr)
      throw std::invalid_argument(std::string("no ") + kind + " '" + item.key() +
                                  "' in one of the networks");
    if (!from->sizes().equals(to->sizes()))
      throw std::invalid_argument(std::string(kind) + " '" + item.key() + "' has different shapes");
    torch::Tensor value = item.value();
    if (value.is_floating_point()) {
      value.copy_(torch::lerp(*from, *to, t));
    } else if (torch::equal(*from, *to)) {
      value.copy_(*from);
    } else {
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
  BlendNamed(out->named_parameters(true), a->named_parameters(true), b->named_parameters(true), t,
             "parameter");
  BlendNamed(out->named_buffers(true), a->named_buffers(true), b->named_buffers(true), t, "buffer");
  out->eval();
  return out;
}

}  // namespace fisherposer
