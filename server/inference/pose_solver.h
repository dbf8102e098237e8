// Runs the network for a batch of session windows: builds x_t and p_t from each session's
// ModelWindow with the model's own feature code (so the daemon computes what `fisherposer
// eval` computes), calls the live Step, and returns one prediction per session. The only
// place where the server meets LibTorch; exceptions from LibTorch are caught by the caller at
// this edge.
#pragma once

#include <vector>

#include "model/fisherposer_network.h"
#include "server/session/model_window.h"

namespace fisherposer::server {

class PoseSolver {
 public:
  // The network is moved to `device` (cpu or cuda); inputs are built on the CPU.
  explicit PoseSolver(FisherPoserNetwork network, torch::Device device = torch::kCPU);
  // windows must be non-empty (each has at least one frame).
  std::vector<PosePrediction> Solve(const std::vector<const ModelWindow*>& windows);
  const ModelConfig& config() const { return network_->config(); }

 private:
  FisherPoserNetwork network_;
  torch::Device device_;
};

}  // namespace fisherposer::server
