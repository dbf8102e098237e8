#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "server/inference/dynamic_batcher.h"
#include "server/net/anti_replay_window.h"
#include "server/session/model_clock.h"
#include "server/session/tracker_history.h"

namespace fisherposer::server {
namespace {

TrackerSample Sample(uint64_t t_ns, double x, double yaw = 0.0) {
  TrackerSample s;
  s.sample_time_ns = t_ns;
  for (auto& d : s.devices) {
    d.position = Eigen::Vector3d(x, 1.6, 0);
    d.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()));
  }
  return s;
}

TEST(AntiReplayWindow, AcceptsEachNumberOnceWithinTheWindow) {
  AntiReplayWindow w;
  EXPECT_EQ(w.CheckAndUpdate(100), AntiReplayWindow::Verdict::kAccept);
  EXPECT_EQ(w.CheckAndUpdate(100), AntiReplayWindow::Verdict::kReplay);
  EXPECT_EQ(w.CheckAndUpdate(98), AntiReplayWindow::Verdict::kAccept);   // reordered: fine
  EXPECT_EQ(w.CheckAndUpdate(98), AntiReplayWindow::Verdict::kReplay);
  EXPECT_EQ(w.CheckAndUpdate(400), AntiReplayWindow::Verdict::kAccept);
  EXPECT_EQ(w.CheckAndUpdate(100), AntiReplayWindow::Verdict::kTooOld);  // 300 behind > 256
  EXPECT_EQ(w.CheckAndUpdate(399), AntiReplayWindow::Verdict::kAccept);
  EXPECT_EQ(w.CheckAndUpdate(145), AntiReplayWindow::Verdict::kAccept);  // 255 behind: inside
  EXPECT_EQ(w.CheckAndUpdate(144), AntiReplayWindow::Verdict::kTooOld);
  EXPECT_EQ(w.highest(), 400u);
}

TEST(TrackerHistory, InterpolatesRefusesOutOfOrderAndReportsGaps) {
  TrackerHistory h(8, 100'000'000);
  EXPECT_EQ(h.Add(Sample(1'000'000'000, 0.0)), TrackerHistory::AddResult::kAdded);
  EXPECT_EQ(h.Add(Sample(1'010'000'000, 1.0, M_PI / 2)), TrackerHistory::AddResult::kAdded);
  EXPECT_EQ(h.Add(Sample(1'005'000'000, 9.0)), TrackerHistory::AddResult::kOutOfOrder);
  EXPECT_EQ(h.Add(Sample(1'010'000'000, 9.0)), TrackerHistory::AddResult::kDuplicateTime);
  const auto mid = h.At(1'005'000'000);
  ASSERT_TRUE(mid);
  EXPECT_NEAR(mid->devices[0].position.x(), 0.5, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(mid->devices[0].orientation).angle(), M_PI / 4, 1e-9);  // slerp
  EXPECT_FALSE(h.At(999'000'000));
  EXPECT_FALSE(h.At(1'011'000'000));
  h.Add(Sample(1'500'000'000, 2.0));  // 490 ms gap: tracking lost in between
  EXPECT_FALSE(h.At(1'200'000'000));
  for (int k = 0; k < 20; ++k) h.Add(Sample(2'000'000'000 + k, 0.0));
  EXPECT_EQ(h.size(), 8u);  // bounded
}

TEST(ModelClock, SixtyHertzFromJitteryNinetyHertzWithGapsAndLeaps) {
  TrackerHistory h(4096);
  ModelClock clock(60.0, 30);
  uint64_t produced = 0, last_index = 0;
  // 2 s of 90 Hz input with +-2 ms jitter (deterministic pattern).
  for (int k = 0; k < 180; ++k) {
    const uint64_t t = 5'000'000'000ull + static_cast<uint64_t>(k * 1e9 / 90.0) + (k % 3) * 1'000'000;
    h.Add(Sample(t, k * 0.01));
    for (const auto& f : clock.DueFrames(h)) {
      if (produced > 0) {
        EXPECT_EQ(f.frame_index, last_index + 1);
      }
      EXPECT_EQ(f.sample_time_ns, 5'000'000'000ull + static_cast<uint64_t>(std::llround(f.frame_index * 1e9 / 60.0)));
      last_index = f.frame_index;
      ++produced;
    }
  }
  EXPECT_GE(produced, 119u);  // 2 s at 60 Hz, minus at most one pending frame
  EXPECT_LE(produced, 121u);
  EXPECT_EQ(clock.skipped(), 0u);
  // A 10 s leap: the clock jumps ahead rather than replaying 600 frames.
  h.Add(Sample(17'000'000'000ull, 5.0));
  const auto after = clock.DueFrames(h);
  EXPECT_LE(after.size(), 30u);
  EXPECT_GT(clock.skipped(), 500u);
}

TEST(DynamicBatcher, FullBatchesLatestWinsBackpressureAndClose) {
  BatcherOptions o;
  o.max_batch = 3;
  o.max_queue = 4;
  o.max_queue_delay = std::chrono::milliseconds(1);
  DynamicBatcher<int> b(o);
  using R = DynamicBatcher<int>::SubmitResult;
  EXPECT_EQ(b.Submit("a", 1), R::kQueued);
  EXPECT_EQ(b.Submit("b", 2), R::kQueued);
  EXPECT_EQ(b.Submit("a", 3), R::kReplacedOlder);  // a's newer frame replaces its queued one
  EXPECT_EQ(b.Submit("c", 4), R::kQueued);
  EXPECT_EQ(b.Submit("d", 5), R::kQueued);
  EXPECT_EQ(b.Submit("e", 6), R::kQueueFull);
  auto batch = b.NextBatch();
  ASSERT_EQ(batch.size(), 3u);
  EXPECT_EQ(batch[0], (std::pair<std::string, int>{"a", 3}));
  EXPECT_EQ(batch[1].first, "b");
  EXPECT_EQ(batch[2].first, "c");
  batch = b.NextBatch();  // a partial batch comes out after the queue delay
  ASSERT_EQ(batch.size(), 1u);
  EXPECT_EQ(batch[0].first, "d");
  std::thread closer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    b.Close();
  });
  EXPECT_TRUE(b.NextBatch().empty());  // woken by Close
  closer.join();
  EXPECT_EQ(b.Submit("f", 7), R::kClosed);
  const auto c = b.counters();
  EXPECT_EQ(c.superseded, 1u);
  EXPECT_EQ(c.rejected_full, 1u);
  EXPECT_EQ(c.batched_requests, 4u);
}

}  // namespace
}  // namespace fisherposer::server
