// The tracking core and its workers with a fake model (tests/support/fake_pose_model.h):
// this target links no LibTorch, so it also shows that the core, the workers and the model
// interface build without it. Poses flow and carry the devices the solve was anchored to, a
// closed session's stream is released, a failing model is counted and recovered from.
#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <mutex>
#include <vector>

#include "server/session/openxr_conversion.h"
#include "server/tracking_core.h"
#include "tests/support/fake_pose_model.h"
#include "tests/support/wait_for.h"

namespace fisherposer::server {
namespace {

using testing::FakePoseModel;
using testing::WaitFor;

class CollectingSink final : public PoseSink {
 public:
  void Deliver(const SharedPoseResult& pose) override {
    std::lock_guard<std::mutex> lock(mu_);
    poses_.push_back(pose);
  }
  std::vector<SharedPoseResult> poses() const {
    std::lock_guard<std::mutex> lock(mu_);
    return poses_;
  }

 private:
  mutable std::mutex mu_;
  std::vector<SharedPoseResult> poses_;
};

// A standing user, OpenXR poses (the HMD at the canonical height).
TrackerSample Standing(uint64_t k) {
  const double h = CanonicalHmdHeight();
  TrackerSample s;
  s.sequence = k + 1;
  s.sample_time_ns = 1'000'000'000ull + static_cast<uint64_t>(std::llround(k * 1e9 / 60.0));
  s.devices[kHeadDevice].position = {0, h, 0};
  s.devices[kLeftHandDevice].position = {0.2, h * 0.55, 0.05};
  s.devices[kRightHandDevice].position = {-0.2, h * 0.55, 0.05};
  ConvertModelSampleToXr(s, XrCalibration{});
  return s;
}

class TrackingCoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* name : {"session", "inference"})
      if (!spdlog::get(name)) spdlog::create<spdlog::sinks::null_sink_mt>(name);
    options_.session.calibration_samples = 5;
    options_.session.rate_limit_hz = 1e6;  // the tests send faster than a headset
    options_.session.rate_burst = 1e6;
    counters_ = std::make_shared<FakePoseModel::Counters>();
  }
  std::unique_ptr<TrackingCore> MakeCore() {
    auto core = std::make_unique<TrackingCore>(
        options_, FakePoseModel::Factory({}, counters_), clock_, metrics_);
    core->Start();
    return core;
  }
  // A subscriber to every session of `core`.
  static std::shared_ptr<CollectingSink> Watch(TrackingCore& core, bool end_markers = false) {
    auto sink = std::make_shared<CollectingSink>();
    SubscriptionFilter everyone;
    everyone.everyone = true;
    everyone.end_markers = end_markers;
    core.hub().Add(everyone, sink);
    return sink;
  }
  // Feeds samples [from, to) of a standing user, as fast as ingest takes them.
  void Feed(TrackingCore& core, const LiveSessionHandle& s, uint64_t from, uint64_t to) {
    for (uint64_t k = from; k < to; ++k) core.Ingest(s, Standing(k), clock_.NowNs());
  }

  TrackingCoreOptions options_;
  SteadyClock clock_;
  MetricsRegistry metrics_;
  std::shared_ptr<FakePoseModel::Counters> counters_;
};

TEST_F(TrackingCoreTest, PublishesPosesWithTheDevicesTheSolveWasAnchoredTo) {
  auto core = MakeCore();
  auto sink = Watch(*core);
  auto session = core->Open("lobby", 0.0f);
  ASSERT_TRUE(session);
  const int64_t frames = 60;
  for (int64_t k = 0; k < frames; ++k) {
    core->Ingest(session, Standing(static_cast<uint64_t>(k)), clock_.NowNs());
    // Not faster than the worker, so that no frame is skipped as overload (the first
    // calibration_samples wait for the height).
    WaitFor([&] { return counters_->frames >= k - 6; }, 2000);
  }
  ASSERT_TRUE(WaitFor([&] { return sink->poses().size() >= 40; })) << sink->poses().size();
  const auto poses = sink->poses();
  const TrackerSample input = Standing(0);  // a standing user does not move
  uint64_t previous = 0;
  for (const auto& p : poses) {
    EXPECT_EQ(p->session_id, session->info.id);
    EXPECT_EQ(p->room, "lobby");
    EXPECT_FALSE(p->session_ended);
    if (&p != &poses.front()) {
      EXPECT_GT(p->model_frame, previous);
    }
    previous = p->model_frame;
    ASSERT_EQ(p->devices_known, 3);
    for (int d = 0; d < 3; ++d) {
      // The device poses as the client sent them (OpenXR world, the user's scale).
      EXPECT_LT((p->devices[d].position.cast<double>() - input.devices[d].position).norm(), 1e-3)
          << "device " << d;
      EXPECT_LT(p->devices[d].orientation.cast<double>().angularDistance(input.devices[d].orientation),
                1e-3)
          << "device " << d;
    }
    ASSERT_TRUE(p->has_confidence);
  }
  EXPECT_GE(metrics_.GetCounter("fisherposer_batches_total", "").value(), 40u);
  core->Stop();
}

TEST_F(TrackingCoreTest, AClosedSessionEndsAndItsStreamIsReleased) {
  auto core = MakeCore();
  const int64_t warm_up_releases = counters_->releases;
  auto sink = Watch(*core, /*end_markers=*/true);
  auto session = core->Open("lobby", 0.0f);
  Feed(*core, session, 0, 20);
  ASSERT_TRUE(WaitFor([&] { return !sink->poses().empty(); }));
  ASSERT_TRUE(core->Close(session->info.id));
  EXPECT_FALSE(core->Close(session->info.id));
  ASSERT_TRUE(WaitFor([&] { return sink->poses().back()->session_ended; }));
  core->Stop();  // the worker frees released streams before its next batch, or on stop
  EXPECT_EQ(counters_->releases - warm_up_releases, 1);
}

TEST_F(TrackingCoreTest, AFailingModelIsCountedAndTheSessionRecovers) {
  auto core = MakeCore();
  auto sink = Watch(*core);
  auto session = core->Open("lobby", 0.0f);
  Feed(*core, session, 0, 10);  // calibration, first poses
  ASSERT_TRUE(WaitFor([&] { return !sink->poses().empty(); }));
  auto& failures = metrics_.GetCounter("fisherposer_inference_failures_total", "");
  counters_->fail = true;
  uint64_t k = 10;
  const auto feed_until = [&](auto done) {
    return WaitFor([&] {
      Feed(*core, session, k, k + 1);
      ++k;
      return done();
    });
  };
  // One worker: once a step failed, the steps before it have published.
  ASSERT_TRUE(feed_until([&] { return failures.value() >= 1; }));
  const size_t before = sink->poses().size();
  ASSERT_TRUE(feed_until([&] { return failures.value() >= 3; }));
  EXPECT_EQ(sink->poses().size(), before);  // nothing published from a failed step
  counters_->fail = false;
  ASSERT_TRUE(feed_until([&] { return sink->poses().size() >= before + 5; }))
      << "no poses after the model recovered";
  core->Stop();
}

}  // namespace
}  // namespace fisherposer::server
