// The hidapi adapter without hardware: a fake HID backend replays recorded reports, with an
// unplug and a re-plug; the layout decodes them; the samples stream into a real daemon.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>

#include "adapters/hid/hid_tracker_source.h"
#include "client/lib/tracking_client.h"
#include "server/edge/wire/proto_conversion.h"
#include "tests/support/test_daemon.h"
#include "tests/support/wait_for.h"

namespace fisherposer::adapters {
namespace {

const char* kLayout = R"(
device: { vendor_id: 0x1209, product_id: 0x7f00 }
report: { id: 3, length: 48 }
head:
  position: { offset: 1, type: i16, scale: 0.001 }
  orientation: { offset: 7, type: i16, scale: 3.0517578125e-05 }
  tracked: { offset: 47, bit: 0 }
left_hand:
  position: { offset: 15, type: i16, scale: 0.001 }
  orientation: { offset: 21, type: i16, scale: 3.0517578125e-05 }
  tracked: { offset: 47, bit: 1 }
right_hand:
  position: { offset: 29, type: f32 }
  orientation: { offset: 41, type: i8, scale: 0.0078125 }
)";

void PutI16(std::vector<uint8_t>& r, size_t at, double v) {
  const int16_t x = static_cast<int16_t>(std::lround(v));
  r[at] = static_cast<uint8_t>(x & 0xff);
  r[at + 1] = static_cast<uint8_t>((x >> 8) & 0xff);
}

// A report for a user standing 1.6 m tall at x = dx, facing -Z, hands down.
std::vector<uint8_t> Report(double dx, bool left_tracked = true) {
  std::vector<uint8_t> r(48, 0);
  r[0] = 3;
  const double pos[3][3] = {{dx, 1.6, 0}, {dx - 0.2, 0.9, 0}, {dx + 0.2, 0.9, 0}};
  for (int a = 0; a < 3; ++a) {
    PutI16(r, 1 + 2 * a, pos[0][a] / 0.001);
    PutI16(r, 15 + 2 * a, pos[1][a] / 0.001);
  }
  PutI16(r, 7 + 6, 32767);   // head quaternion w = 1
  PutI16(r, 21 + 6, 32767);  // left
  for (int a = 0; a < 3; ++a) {
    const float f = static_cast<float>(pos[2][a]);
    std::memcpy(&r[29 + 4 * a], &f, 4);
  }
  r[41 + 3] = 127;  // right w
  r[47] = static_cast<uint8_t>(1 | (left_tracked ? 2 : 0));
  return r;
}

// Scripted device: `plugged` decides enumeration; reads pop queued reports, -1 when unplugged.
struct Script {
  std::mutex mu;
  bool plugged = true;
  std::deque<std::vector<uint8_t>> reports;
};

class FakeDevice final : public HidDevice {
 public:
  explicit FakeDevice(std::shared_ptr<Script> s) : s_(std::move(s)) {}
  int Read(uint8_t* buf, size_t capacity, int timeout_ms) override {
    {
      std::lock_guard<std::mutex> lock(s_->mu);
      if (!s_->plugged) return -1;
      if (!s_->reports.empty()) {
        const auto r = s_->reports.front();
        s_->reports.pop_front();
        const size_t n = std::min(capacity, r.size());
        std::memcpy(buf, r.data(), n);
        return static_cast<int>(n);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 2)));
    return 0;
  }

 private:
  std::shared_ptr<Script> s_;
};

class FakeBackend final : public HidBackend {
 public:
  explicit FakeBackend(std::shared_ptr<Script> s) : s_(std::move(s)) {}
  std::vector<HidDeviceInfo> Enumerate(uint16_t vid, uint16_t pid) override {
    std::lock_guard<std::mutex> lock(s_->mu);
    if (!s_->plugged || vid != 0x1209 || pid != 0x7f00) return {};
    return {{"/dev/hidraw-fake", vid, pid, "T1"}};
  }
  std::unique_ptr<HidDevice> Open(const std::string&) override {
    return std::make_unique<FakeDevice>(s_);
  }

 private:
  std::shared_ptr<Script> s_;
};

using testing::WaitFor;

TEST(ReportLayout, DecodesEveryFieldTypeAndChecksTheReport) {
  const auto layout = ReportLayout::FromYamlText(kLayout);
  EXPECT_EQ(layout.vendor_id, 0x1209);
  const auto r = Report(0.5, /*left_tracked=*/false);
  const auto s = layout.Decode(r.data(), r.size());
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->devices[0].position.y(), 1.6, 1e-3);
  EXPECT_NEAR(s->devices[0].position.x(), 0.5, 1e-3);
  EXPECT_NEAR(s->devices[1].position.x(), 0.3, 1e-3);
  EXPECT_NEAR(s->devices[2].position.x(), 0.7, 1e-6);     // f32
  EXPECT_NEAR(s->devices[2].orientation.w(), 1.0, 1e-9);  // i8, renormalised
  EXPECT_TRUE(s->devices[0].tracked);
  EXPECT_FALSE(s->devices[1].tracked);
  auto wrong_id = r;
  wrong_id[0] = 4;
  EXPECT_FALSE(layout.Decode(wrong_id.data(), wrong_id.size()));
  EXPECT_FALSE(layout.Decode(r.data(), 20));  // short report
}

TEST(ReportLayout, ClearErrors) {
  EXPECT_THROW(ReportLayout::FromYamlText("head: {}\n"), LayoutError);
  try {
    ReportLayout::FromYamlText(std::string(kLayout) + "\n", "x.yaml");
    ReportLayout::FromYamlText(R"(report: { length: 8 }
head: { position: { offset: 0, type: f32 }, orientation: { offset: 12, type: f32 } }
left_hand: { position: { offset: 0, type: f32 }, orientation: { offset: 12, type: f32 } }
right_hand: { position: { offset: 0, type: f64 }, orientation: { offset: 12, type: f32 } }
)",
                               "bad.yaml");
    FAIL();
  } catch (const LayoutError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml: right_hand.position.type"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ReportLayout::FromYamlFile("/nonexistent.yaml"), LayoutError);
  // The shipped example is the test's layout (plus a right-hand tracked bit).
  const auto example = ReportLayout::FromYamlFile(std::string(FISHERPOSER_SOURCE_DIR) +
                                                  "/adapters/hid/examples/fp-tracker-v1.yaml");
  const auto r = Report(0.1);
  const auto s = example.Decode(r.data(), r.size());
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->devices[1].position.y(), 0.9, 1e-3);
}

TEST(HidTrackerSource, SurvivesUnplugAndReplugAndStreamsIntoTheDaemon) {
  testing::StreamingSession session("hid");  // height estimated from the standing head
  auto& stream = session.stream;
  auto& poses = session.poses;
  const auto& t = session.ticket;

  auto script = std::make_shared<Script>();
  for (int k = 0; k < 40; ++k) script->reports.push_back(Report(0.001 * k));
  std::atomic<uint64_t> samples{0};
  HidTrackerSource source(
      std::make_unique<FakeBackend>(script), ReportLayout::FromYamlText(kLayout),
      [&](const server::TrackerSample& s) {
        v1::TrackerFrame f;
        server::ToProto(s, t.id, &f);
        stream->Send(f);
        ++samples;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));  // ~200 Hz device
      },
      /*rescan_ms=*/5);
  source.Start();
  ASSERT_TRUE(WaitFor([&] { return samples >= 40; }));
  {
    std::lock_guard<std::mutex> lock(script->mu);
    script->plugged = false;
  }
  ASSERT_TRUE(WaitFor([&] { return source.stats().disconnects == 1 && !source.connected(); }));
  {
    std::lock_guard<std::mutex> lock(script->mu);
    for (int k = 40; k < 80; ++k) script->reports.push_back(Report(0.001 * k));
    script->reports.push_back(std::vector<uint8_t>(48, 0));  // garbage: wrong report id
    script->plugged = true;
  }
  ASSERT_TRUE(WaitFor([&] { return samples >= 80 && source.stats().undecodable == 1; }));
  source.Stop();
  const auto st = source.stats();
  EXPECT_EQ(st.connects, 2u);
  EXPECT_EQ(st.decoded, 80u);
  // The daemon turned them into 60 Hz poses (80 samples at ~200 Hz span ~0.4 s; the height
  // is estimated from the standing head).
  EXPECT_TRUE(WaitFor([&] { return poses >= 15; })) << poses.load();
  stream->CloseSending();
  stream->Finish();
}

}  // namespace
}  // namespace fisherposer::adapters
