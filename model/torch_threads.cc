#include "model/torch_threads.h"

#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <thread>

namespace fisherposer {

void ConfigureTorchThreads(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  torch::set_num_threads(threads);
  static bool interop_set = false;  // at::set_num_interop_threads may only be called once
  if (!interop_set) {
    at::set_num_interop_threads(1);
    interop_set = true;
  }
}

std::string DescribeTorchThreads() {
  return "intra-op threads " + std::to_string(at::get_num_threads()) + ", inter-op threads " +
         std::to_string(at::get_num_interop_threads());
}

}  // namespace fisherposer
