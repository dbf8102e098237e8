#include <gtest/gtest.h>
#include <torch/torch.h>

#include <stdexcept>

#include "model/tracker_features.h"
#include "model/weight_interpolation.h"
#include "tests/support/small_model_config.h"

namespace fisherposer {
namespace {

FisherPoserNetwork Random(uint64_t seed,
                          ModelConfig config = testing::SmallModelConfig(ModelVariant::kFull, 16,
                                                                         8)) {
  torch::manual_seed(seed);
  FisherPoserNetwork net(config);
  net->eval();
  return net;
}

TEST(WeightInterpolation, EveryParameterLiesOnTheLineBetweenTheTwo) {
  const auto a = Random(1), b = Random(2);
  const auto mid = InterpolateWeights(a, b, 0.25);
  const auto pa = a->named_parameters(), pb = b->named_parameters();
  ASSERT_GT(mid->named_parameters().size(), 10u);
  for (const auto& item : mid->named_parameters()) {
    const auto expected = 0.75 * pa[item.key()] + 0.25 * pb[item.key()];
    EXPECT_TRUE(torch::allclose(item.value(), expected, 1e-6, 1e-6)) << item.key();
  }
  // The inputs are left as they were.
  EXPECT_TRUE(torch::equal(a->named_parameters()[pa.keys()[0]],
                           Random(1)->named_parameters()[pa.keys()[0]]));
}

TEST(WeightInterpolation, TheEndsAreTheTwoNetworks) {
  auto a = Random(3), b = Random(4);
  const auto x = torch::randn({1, 5, kTrackerFeatureDim}),
             p = torch::randn({1, 5, kPoseHistoryDim});
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::allclose(InterpolateWeights(a, b, 0.0)->forward(x, p).rotation,
                              a->forward(x, p).rotation));
  EXPECT_TRUE(torch::allclose(InterpolateWeights(a, b, 1.0)->forward(x, p).rotation,
                              b->forward(x, p).rotation));
  EXPECT_FALSE(torch::allclose(InterpolateWeights(a, b, 0.5)->forward(x, p).rotation,
                               a->forward(x, p).rotation));
}

TEST(WeightInterpolation, RefusesOtherArchitecturesAndWeightsOutsideTheSegment) {
  const auto a = Random(5);
  EXPECT_THROW(
      InterpolateWeights(a, Random(6, testing::SmallModelConfig(ModelVariant::kFull, 32, 8)), 0.5),
      std::invalid_argument);
  EXPECT_THROW(InterpolateWeights(
                   a, Random(6, testing::SmallModelConfig(ModelVariant::kFisher, 16, 8)), 0.5),
               std::invalid_argument);
  EXPECT_THROW(InterpolateWeights(a, Random(6), 1.5), std::invalid_argument);
  EXPECT_THROW(InterpolateWeights(a, Random(6), -0.1), std::invalid_argument);
  EXPECT_THROW(InterpolateWeights(a, Random(6), std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace fisherposer
