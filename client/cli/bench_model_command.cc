// fisherposer bench-model: time per live streaming step (full windows of W frames, heads for
// the newest frame) at several batch sizes, and the tracker-anchored refinement's time per
// session-frame on one core after it. A benchmark, not a test: it prints numbers.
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
#include "model/anchored_solve.h"
#include "model/checkpoint.h"
#include "model/kinematics_eigen.h"
#include "model/torch_threads.h"
#include "model/tracker_features.h"

namespace fisherposer::cli {
namespace po = boost::program_options;

namespace {
// Device poses of a person standing with the arms down, 5 cm off wherever the network puts
// the hands: work for the refinement like a live frame's.
std::array<DevicePose, kNumDevicePoses> StandingDevices() {
  JointRotations r;
  r.fill(Eigen::Matrix3f::Identity());
  r[kLeftShoulder] = Eigen::AngleAxisf(-1.3f, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  r[kRightShoulder] = Eigen::AngleAxisf(1.3f, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  const auto pose = ForwardKinematicsEigen(r, Eigen::Vector3f(0, kRestPelvisHeight, 0));
  std::array<DevicePose, kNumDevicePoses> d;
  for (int i = 0; i < kNumDevicePoses; ++i) {
    const int j = kTrackerJoints[i];
    d[i] = DeviceFromJoint(i, pose.global_rotations[j].cast<double>(),
                           pose.positions[j].cast<double>() + Eigen::Vector3d(0.03, 0.0, 0.04) * (i > 0));
  }
  return d;
}

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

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
            << "p50 ms" << std::setw(12) << "p95 ms" << std::setw(16) << "us/session"
            << std::setw(20) << "refine us/frame" << std::setw(20) << "refine p99 us" << "\n";
  const auto devices = StandingDevices();
  for (const int64_t B : ParseList(batches_text)) {
    const auto x = torch::randn({B, W, kTrackerFeatureDim});
    const auto p = torch::randn({B, W, kPoseHistoryDim}) * 0.3;
    const auto lengths = torch::full({B}, W, torch::kLong);
    for (int i = 0; i < 3; ++i) net->Step(x, p, lengths);  // warm-up
    std::vector<double> ms, refine_us;
    std::vector<AnchoredSolver> solvers(B);  // one per session, warm-started frame to frame
    for (int i = 0; i < iterations; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto out = net->Step(x, p, lengths);
      (void)out.rotation.data_ptr<float>();
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      const auto rot = out.rotation.contiguous();
      const auto conc = out.concentration.defined() ? out.concentration.contiguous() : torch::Tensor();
      for (int64_t b = 0; b < B; ++b) {
        AnchoredSolveInput in;
        in.devices = devices;
        const torch::Tensor rb = rot[b];
        const auto ra = rb.accessor<float, 3>();
        for (int j = 0; j < kNumJoints; ++j)
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) in.rotations[j](r, c) = ra[j][r][c];
        if (conc.defined()) {
          in.has_concentration = true;
          const torch::Tensor cb = conc[b];
          const auto ca = cb.accessor<float, 2>();
          for (int j = 0; j < kNumJoints; ++j) in.concentration[j] = Eigen::Vector3f(ca[j][0], ca[j][1], ca[j][2]);
        }
        const auto r0 = std::chrono::steady_clock::now();
        const auto refined = solvers[b].Solve(in);
        refine_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - r0).count());
        (void)refined;
      }
    }
    std::sort(ms.begin(), ms.end());
    double mean = 0, refine_mean = 0;
    for (double v : ms) mean += v / ms.size();
    for (double v : refine_us) refine_mean += v / refine_us.size();
    const double p50 = ms[ms.size() / 2], p95 = ms[std::min(ms.size() - 1, ms.size() * 95 / 100)];
    std::cout << std::left << std::fixed << std::setprecision(2) << std::setw(8) << B << std::setw(12)
              << mean << std::setw(12) << p50 << std::setw(12) << p95 << std::setw(16)
              << std::setprecision(0) << mean * 1000.0 / B << std::setw(20) << std::setprecision(1)
              << refine_mean << std::setw(20) << Percentile(refine_us, 0.99) << "\n";
  }
  return 0;
}

}  // namespace fisherposer::cli
