// fisherposer bench-model: time per live streaming step (full windows of W frames, heads for
// the newest frame) at several batch sizes. A benchmark, not a test: it prints numbers.
#include <boost/program_options.hpp>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "client/cli/command.h"
#include "client/cli/options.h"
#include "model/checkpoint.h"
#include "model/torch_threads.h"
#include "model/tracker_features.h"

namespace fisherposer::cli {
namespace po = boost::program_options;

namespace {
std::vector<int64_t> ParseList(const std::string& s) {
  std::vector<int64_t> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const long v = std::stol(item);
    if (v < 1) throw std::invalid_argument("batch sizes must be >= 1");
    out.push_back(v);
  }
  return out;
}
}  // namespace

int RunBenchModel(int argc, char** argv) {
  std::string model_path, batches_text, variant;
  int threads = 0, iterations = 0;
  po::options_description opts("fisherposer bench-model [options]");
  opts.add_options()("help,h", "show this help")(
      "model", po::value(&model_path)->default_value(""),
      "checkpoint to time (default: the shipped model, else a randomly initialised network)")(
      "variant", po::value(&variant)->default_value("full"),
      "variant for a randomly initialised network: ar, ar-gaussian, fisher, fisher-part, full")(
      "batches", po::value(&batches_text)->default_value("1,8,32,128"), "comma-separated batch sizes")(
      "iterations", po::value(&iterations)->default_value(30), "timed steps per batch size")(
      "threads", po::value(&threads)->default_value(0), "intra-op threads (0 = one per core)");
  if (!ParseOptions(argc, argv, opts)) return 0;
  if (iterations < 1) throw std::invalid_argument("--iterations must be >= 1");

  ConfigureTorchThreads(threads);
  torch::NoGradGuard no_grad;
  std::string source;
  FisherPoserNetwork net = LoadModelOrRandom(model_path, ParseVariant(variant), &source);
  net->eval();
  const auto& cfg = net->config();
  const int64_t W = cfg.window;
  std::cout << "model: " << source << "\n"
            << "variant: " << VariantName(cfg.variant) << ", parameters: " << net->ParameterCount()
            << "\n"
            << "torch: " << DescribeTorchThreads() << ", device cpu, float32, window " << W << "\n\n"
            << std::left << std::setw(8) << "batch" << std::setw(12) << "mean ms" << std::setw(12)
            << "p50 ms" << std::setw(12) << "p95 ms" << std::setw(16) << "us/session" << "\n";
  for (const int64_t B : ParseList(batches_text)) {
    const auto x = torch::randn({B, W, kTrackerFeatureDim});
    const auto p = torch::randn({B, W, kPoseHistoryDim}) * 0.3;
    const auto lengths = torch::full({B}, W, torch::kLong);
    for (int i = 0; i < 3; ++i) net->Step(x, p, lengths);  // warm-up
    std::vector<double> ms;
    for (int i = 0; i < iterations; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto out = net->Step(x, p, lengths);
      (void)out.rotation.data_ptr<float>();
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    double mean = 0;
    for (double v : ms) mean += v / ms.size();
    const double p50 = ms[ms.size() / 2], p95 = ms[std::min(ms.size() - 1, ms.size() * 95 / 100)];
    std::cout << std::left << std::fixed << std::setprecision(2) << std::setw(8) << B << std::setw(12)
              << mean << std::setw(12) << p50 << std::setw(12) << p95 << std::setw(16)
              << std::setprecision(0) << mean * 1000.0 / B << "\n";
  }
  return 0;
}

}  // namespace fisherposer::cli
