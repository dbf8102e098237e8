// Writes a small randomly initialised checkpoint (tests that run the real programs use it).
#include <torch/torch.h>

#include <iostream>

#include "model/checkpoint.h"
#include "tests/support/small_model_config.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: write_small_checkpoint OUT.fpck\n";
    return 2;
  }
  torch::manual_seed(3);
  fisherposer::FisherPoserNetwork net(fisherposer::testing::SmallModelConfig());
  fisherposer::SaveCheckpoint(argv[1], net);
  return 0;
}
