#include <gtest/gtest.h>
#include <torch/torch.h>
#include <zlib.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "model/checkpoint.h"
#include "model/tracker_features.h"
#include "tests/support/small_model_config.h"

namespace fisherposer {
namespace {

namespace fs = std::filesystem;

ModelConfig Small(ModelVariant v) {
  ModelConfig c = testing::SmallModelConfig(v, 16, 8);
  c.metadata["trained_steps"] = "123";
  return c;
}

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("fp_ckpt_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string Read(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
  }
  static void Write(const std::string& p, const std::string& bytes) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
  }
  void ExpectLoadError(const std::string& path, const std::string& fragment) {
    try {
      LoadCheckpoint(path);
      ADD_FAILURE() << "loaded " << path;
    } catch (const CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  fs::path dir_;
};

TEST_F(CheckpointTest, RoundTripGivesIdenticalOutputsAndConfig) {
  torch::manual_seed(1);
  FisherPoserNetwork net(Small(ModelVariant::kFull));
  net->eval();
  SaveCheckpoint(Path("m.fpck"), net);
  auto loaded = LoadCheckpoint(Path("m.fpck"));
  EXPECT_TRUE(loaded.config.SameArchitecture(net->config()));
  EXPECT_EQ(loaded.config.metadata.at("trained_steps"), "123");
  const auto x = torch::randn({1, 5, kTrackerFeatureDim}), p = torch::randn({1, 5, kPoseHistoryDim});
  torch::NoGradGuard ng;
  EXPECT_TRUE(torch::equal(net->forward(x, p).rotation, loaded.network->forward(x, p).rotation));
  EXPECT_FALSE(fs::exists(Path("m.fpck.tmp")));
}

TEST_F(CheckpointTest, EveryVariantRoundTrips) {
  for (auto v : {ModelVariant::kAr, ModelVariant::kArGaussian, ModelVariant::kFisher,
                 ModelVariant::kFisherPart}) {
    FisherPoserNetwork net(Small(v));
    SaveCheckpoint(Path("v.fpck"), net);
    EXPECT_EQ(LoadCheckpoint(Path("v.fpck")).config.variant, v);
  }
}

TEST_F(CheckpointTest, BadFilesGiveClearErrors) {
  FisherPoserNetwork net(Small(ModelVariant::kFisher));
  SaveCheckpoint(Path("good.fpck"), net);
  const std::string good = Read(Path("good.fpck"));

  ExpectLoadError(Path("missing.fpck"), "cannot open");
  Write(Path("text.fpck"), "hello world\n");
  ExpectLoadError(Path("text.fpck"), "not a FisherPoser checkpoint");
  Write(Path("short.fpck"), good.substr(0, good.size() / 2));
  ExpectLoadError(Path("short.fpck"), "truncated");
  std::string flipped = good;
  flipped[flipped.size() - 100] ^= 0x5a;
  Write(Path("flipped.fpck"), flipped);
  ExpectLoadError(Path("flipped.fpck"), "CRC mismatch");
  std::string newer = good;
  newer.replace(0, std::string("FISHERPOSER-CHECKPOINT 2").size(), "FISHERPOSER-CHECKPOINT 9");
  Write(Path("newer.fpck"), newer);
  ExpectLoadError(Path("newer.fpck"), "newer than this program");
  // Version 1 models were trained on joint frames, not device poses: never run them.
  std::string v1 = good;
  v1.replace(0, std::string("FISHERPOSER-CHECKPOINT 2").size(), "FISHERPOSER-CHECKPOINT 1");
  Write(Path("v1.fpck"), v1);
  ExpectLoadError(Path("v1.fpck"), "old tracker convention");
  EXPECT_NO_THROW(LoadCheckpoint(Path("v1.fpck"), /*weights_only_of_old_convention=*/true));
  Write(Path("empty.fpck"), "");
  ExpectLoadError(Path("empty.fpck"), "not a FisherPoser checkpoint");
}

// Rebuilds a file with another config but the same weights (valid CRC): the weights no
// longer fit, which must be an error naming the problem, not a crash.
TEST_F(CheckpointTest, WeightsNotMatchingConfigAreRejected) {
  FisherPoserNetwork net(Small(ModelVariant::kFisher));
  SaveCheckpoint(Path("a.fpck"), net);
  const std::string bytes = Read(Path("a.fpck"));
  std::istringstream is(bytes);
  std::string l1, l2, l3;
  std::getline(is, l1);
  std::getline(is, l2);
  std::getline(is, l3);
  const size_t config_bytes = std::stoul(l2.substr(l2.find(' ') + 1));
  const size_t header = l1.size() + l2.size() + l3.size() + 3;
  const std::string payload = bytes.substr(header + config_bytes);
  const std::string config = Small(ModelVariant::kFull).ToText();
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(config.data()), config.size());
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()), payload.size());
  char hex[16];
  std::snprintf(hex, sizeof(hex), "%08lx", crc);
  Write(Path("b.fpck"), l1 + "\nconfig-bytes " + std::to_string(config.size()) + "\npayload-bytes " +
                            std::to_string(payload.size()) + " crc32 " + hex + "\n" + config + payload);
  ExpectLoadError(Path("b.fpck"), "weights do not match");

  // And an invalid config value is reported with its line.
  const std::string bad_config = "variant = full\nmodel_dim = banana\n";
  crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(bad_config.data()), bad_config.size());
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()), payload.size());
  std::snprintf(hex, sizeof(hex), "%08lx", crc);
  Write(Path("c.fpck"), l1 + "\nconfig-bytes " + std::to_string(bad_config.size()) + "\npayload-bytes " +
                            std::to_string(payload.size()) + " crc32 " + hex + "\n" + bad_config + payload);
  ExpectLoadError(Path("c.fpck"), "config line 2");
}

TEST(ModelConfigText, RoundTripAndErrors) {
  ModelConfig c;
  c.variant = ModelVariant::kArGaussian;
  c.refine_lambda = 0.25;
  c.metadata["data"] = "bandai train split";
  const auto back = ModelConfig::FromText(c.ToText());
  EXPECT_TRUE(back.SameArchitecture(c));
  EXPECT_EQ(back.metadata.at("data"), "bandai train split");
  EXPECT_THROW(ModelConfig::FromText("variant = huge\n"), std::invalid_argument);
  EXPECT_THROW(ModelConfig::FromText("colour = blue\n"), std::invalid_argument);
  EXPECT_THROW(ModelConfig::FromText("num_heads = 5\n"), std::invalid_argument);  // 256 % 5 != 0
  EXPECT_THROW(ModelConfig::FromText("no equals sign\n"), std::invalid_argument);
}

}  // namespace
}  // namespace fisherposer
