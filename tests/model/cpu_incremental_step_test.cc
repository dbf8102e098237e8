// The live step in plain C++ (model/cpu_incremental_step.h) against the LibTorch reference: the
// band-masked clip forward at every frame of long streams, through skipped (encoder-only)
// frames, a reset rebuilt from history, and both slot layouts; and where it is used.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/fisherposer_network.h"
#include "model/packed_linear.h"
#include "model/stream_cache.h"
#include "model/tracker_features.h"
#include "tests/support/small_model_config.h"

namespace fisherposer {
namespace {

// Widths that are not multiples of the kernels' 16-wide panels or of the 8- and 16-float
// vector loops (head dimension 10, pooled 20, feed-forward 80).
ModelConfig V2Config(ModelVariant variant = ModelVariant::kFull) {
  auto c = testing::SmallModelConfig(variant, 40, 7);
  c.model_version = 2;
  return c;
}

struct Stream {
  torch::Tensor x, p;  // [F,45], [F,198]
};

Stream RandomStream(int64_t frames) {
  return {torch::randn({frames, kTrackerFeatureDim}), torch::randn({frames, kPoseHistoryDim}) * 0.5};
}

TEST(CpuIncrementalStep, EqualsTheClipForwardAtEveryFrameThroughSkipsAndAReset) {
  if (!PackedLinearWeights::Supported()) GTEST_SKIP() << "no packed float32 kernel on this CPU";
  torch::manual_seed(21);
  FisherPoserNetwork net(V2Config());
  net->eval();
  net->SetMatmulPrecision(MatmulPrecision::kFloat32);
  ASSERT_TRUE(net->HasCpuIncrementalStep());
  torch::NoGradGuard no_grad;
  // Three sessions of different lengths on slots 4, 1, 2 of a 6-slot cache: batches of
  // non-adjacent slots, and (when session 0 pauses) of adjacent ones.
  const std::vector<Stream> streams = {RandomStream(330), RandomStream(305), RandomStream(300)};
  const std::vector<int64_t> slot = {4, 1, 2};
  std::vector<PoseOutput> clip;
  for (const auto& s : streams) clip.push_back(net->forward(s.x.unsqueeze(0), s.p.unsqueeze(0)));
  StreamCache cache(net->config(), 6);

  auto skipped = [](size_t s, int64_t t) { return (s == 0 && t >= 100 && t < 104) || (s == 2 && t % 50 == 7); };
  const int64_t reset_at = 200;  // session 1 loses its cache here and is rebuilt from its history
  int64_t compared = 0;
  double worst_rotation = 0, worst_concentration = 0;
  for (int64_t t = 0; t < 330; ++t) {
    if (t == reset_at) {
      cache.Reset(slot[1]);
      for (int64_t h = 0; h < t; ++h)
        net->StepIncremental(cache, {slot[1]}, streams[1].x[h].unsqueeze(0), streams[1].p[h].unsqueeze(0), false);
    }
    std::vector<size_t> solve, skip;
    for (size_t s = 0; s < streams.size(); ++s) {
      if (t >= streams[s].x.size(0)) continue;
      (skipped(s, t) ? skip : solve).push_back(s);
    }
    auto feed = [&](const std::vector<size_t>& which, bool heads) {
      if (which.empty()) return PoseOutput{};
      std::vector<int64_t> slots;
      std::vector<torch::Tensor> x, p;
      for (auto s : which) {
        slots.push_back(slot[s]);
        x.push_back(streams[s].x[t]);
        p.push_back(streams[s].p[t]);
      }
      return net->StepIncremental(cache, slots, torch::stack(x), torch::stack(p), heads);
    };
    EXPECT_FALSE(feed(skip, false).rotation.defined());
    const auto out = feed(solve, true);
    for (size_t k = 0; k < solve.size(); ++k) {
      const size_t s = solve[k];
      const auto& want_rotation = clip[s].rotation[0][t];
      const auto& want_concentration = clip[s].concentration[0][t];
      worst_rotation = std::max(worst_rotation, (out.rotation[k] - want_rotation).abs().max().item<double>());
      worst_concentration = std::max(
          worst_concentration,
          ((out.concentration[k] - want_concentration).abs() / want_concentration).max().item<double>());
      ++compared;
    }
  }
  EXPECT_LT(worst_rotation, 1e-5);
  EXPECT_LT(worst_concentration, 1e-5);
  EXPECT_EQ(compared, 330 + 305 + 300 - 4 - 6);
  EXPECT_EQ(cache.frames(slot[0]), 330);
  EXPECT_EQ(cache.frames(slot[1]), 305);
  EXPECT_EQ(cache.frames(slot[2]), 300);
}

TEST(CpuIncrementalStep, RunsOnlyWhereTheNetworkQualifies) {
  torch::manual_seed(22);
  FisherPoserNetwork full(V2Config());
  EXPECT_FALSE(full->HasCpuIncrementalStep()) << "without packed copies the LibTorch path runs";
  full->SetMatmulPrecision(MatmulPrecision::kFloat32);
  EXPECT_EQ(full->HasCpuIncrementalStep(), PackedLinearWeights::Supported());
  full->SetMatmulPrecision(MatmulPrecision::kBFloat16);
  EXPECT_FALSE(full->HasCpuIncrementalStep());

  FisherPoserNetwork part(V2Config(ModelVariant::kFisherPart));
  part->SetMatmulPrecision(MatmulPrecision::kFloat32);
  EXPECT_FALSE(part->HasCpuIncrementalStep());
  auto v1_config = V2Config();
  v1_config.model_version = 1;
  FisherPoserNetwork v1(v1_config);
  v1->SetMatmulPrecision(MatmulPrecision::kFloat32);
  EXPECT_FALSE(v1->HasCpuIncrementalStep());
}

TEST(CpuIncrementalStep, RefusesAnotherNetworksCacheAndUnknownSlots) {
  if (!PackedLinearWeights::Supported()) GTEST_SKIP() << "no packed float32 kernel on this CPU";
  torch::manual_seed(23);
  FisherPoserNetwork net(V2Config());
  net->eval();
  net->SetMatmulPrecision(MatmulPrecision::kFloat32);
  torch::NoGradGuard no_grad;
  auto other = V2Config();
  other.window = 9;
  StreamCache wrong(other, 2), cache(net->config(), 2);
  const auto x = torch::randn({1, kTrackerFeatureDim}), p = torch::randn({1, kPoseHistoryDim});
  EXPECT_THROW(net->StepIncremental(wrong, {0}, x, p), std::exception);
  EXPECT_THROW(net->StepIncremental(cache, {2}, x, p), std::exception);
  EXPECT_EQ(cache.frames(0), 0);
  EXPECT_EQ(cache.frames(1), 0);
}

}  // namespace
}  // namespace fisherposer
