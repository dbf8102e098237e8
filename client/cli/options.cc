#include "client/cli/options.h"

#include <torch/torch.h>

#include <filesystem>
#include <iostream>

#include "client/cli/command.h"
#include "model/checkpoint.h"

namespace fisherposer::cli {
namespace po = boost::program_options;

bool ParseOptions(int argc, char** argv, const po::options_description& opts) {
  po::variables_map vm;
  po::store(po::parse_command_line(argc, argv, opts), vm);
  if (vm.count("help")) {
    std::cout << opts << "\n";
    return false;
  }
  po::notify(vm);
  return true;
}

FisherPoserNetwork LoadModelOrRandom(const std::string& path_in, ModelVariant variant, std::string* description) {
  std::string path = path_in;
  if (path.empty() && std::filesystem::exists(DefaultModelPath())) path = DefaultModelPath();
  if (!path.empty()) {
    auto net = LoadCheckpoint(path).network;
    *description = path;
    return net;
  }
  torch::manual_seed(0);
  ModelConfig config;
  config.variant = variant;
  *description = "no shipped checkpoint yet -- a randomly initialised network (" + VariantName(variant) + ")";
  return FisherPoserNetwork(config);
}

}  // namespace fisherposer::cli
