// The OpenXR adapter without hardware: the real OpenXR loader, pointed by XR_RUNTIME_JSON at
// a fake runtime built by the tests (fake_openxr_runtime.cc), serving scripted poses.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "adapters/openxr/openxr_tracker_source.h"
#include "client/lib/tracking_client.h"
#include "server/edge/wire/proto_conversion.h"
#include "tests/support/test_daemon.h"

namespace fisherposer::adapters {
namespace {

class OpenXrAdapter : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto dir =
        std::filesystem::temp_directory_path() / ("fisherposer-xr-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    const auto manifest = dir / "fake_runtime.json";
    std::ofstream(manifest)
        << R"({"file_format_version": "1.0.0", "runtime": {"name": "fake", "library_path": ")"
        << FAKE_OPENXR_RUNTIME << "\"}}\n";
    setenv("XR_RUNTIME_JSON", manifest.c_str(), 1);
  }
};

TEST_F(OpenXrAdapter, ReadsHeadAndGripsThroughTheLoader) {
  OpenXrTrackerSource source;
  EXPECT_EQ(source.runtime_name(), "FisherPoser fake runtime");
  std::vector<server::TrackerSample> samples;
  for (int k = 0; k < 200 && samples.size() < 45; ++k)
    if (auto s = source.Next()) samples.push_back(*s);
  ASSERT_EQ(samples.size(), 45u);
  for (size_t i = 1; i < samples.size(); ++i)
    EXPECT_EQ(samples[i].sample_time_ns - samples[i - 1].sample_time_ns, 11'111'111u);
  EXPECT_NEAR(samples[0].devices[server::kHeadDevice].position.y(), 1.6, 1e-6);
  EXPECT_NEAR(samples[0].devices[server::kLeftHandDevice].position.x(), -0.2, 1e-6);
  EXPECT_NEAR(samples[22].devices[server::kHeadDevice].position.x(),
              0.1 * std::sin(2 * M_PI * 22 / 90.0 / 2.0), 1e-5);
  EXPECT_TRUE(samples[29].devices[server::kLeftHandDevice].tracked);
  EXPECT_FALSE(samples[30].devices[server::kLeftHandDevice].tracked);  // the scripted tracking loss
  EXPECT_TRUE(samples[40].devices[server::kLeftHandDevice].tracked);
  EXPECT_TRUE(samples[30].devices[server::kRightHandDevice].tracked);
}

TEST_F(OpenXrAdapter, StreamsIntoTheDaemon) {
  testing::StreamingSession session("xr");  // height estimated from the standing head
  auto& stream = session.stream;
  auto& poses = session.poses;
  const auto& t = session.ticket;
  OpenXrTrackerSource source;
  size_t sent = 0;
  for (int k = 0; k < 400 && sent < 90; ++k) {  // 1 s of a 90 Hz runtime
    auto s = source.Next();
    if (!s) continue;
    v1::TrackerFrame f;
    server::ToProto(*s, t.id, &f);
    ASSERT_TRUE(stream->Send(f));
    ++sent;
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (poses < 40 && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_GE(poses.load(), 40u);  // ~60 model frames; calibration and the tracking loss cost a few
  stream->CloseSending();
  stream->Finish();
}

}  // namespace
}  // namespace fisherposer::adapters
