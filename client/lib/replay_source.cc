#include "client/lib/replay_source.h"

#include <torch/torch.h>

#include <cmath>
#include <filesystem>

#include "model/motion_loader.h"
#include "model/smpl_motion.h"
#include "server/session/openxr_conversion.h"
#include "server/session/tracker_history.h"

namespace fisherposer::client {

ReplayClip MakeReplayClip(const std::string& name, const TrackerSignals& clean,
                          const ReplayOptions& options) {
  TrackerRealism realism = options.realism;
  const TrackerSignals s = ApplyTrackerRealism(clean, realism);
  const auto pos = s.positions.to(torch::kDouble).contiguous(),
             rot = s.rotations.to(torch::kDouble).contiguous();
  const auto pa = pos.accessor<double, 3>();
  const auto ra = rot.accessor<double, 4>();
  const int64_t T = pos.size(0);
  // The 60 fps signal into a history, then sampled at the client's rate.
  server::TrackerHistory history(static_cast<size_t>(T) + 1, 1'000'000'000ull);
  for (int64_t t = 0; t < T; ++t) {
    server::TrackerSample m;
    m.sample_time_ns = static_cast<uint64_t>(std::llround(t * 1e9 / 60.0));
    for (int d = 0; d < 3; ++d) {
      Eigen::Matrix3d R;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) R(a, b) = ra[t][d][a][b];
      m.devices[d].position = Eigen::Vector3d(pa[t][d][0], pa[t][d][1], pa[t][d][2]);
      m.devices[d].orientation = Eigen::Quaterniond(R).normalized();
    }
    history.Add(m);
  }
  ReplayClip clip;
  clip.name = name;
  clip.rate_hz = options.rate_hz;
  if (T == 0) return clip;
  const uint64_t end = history.newest_ns();
  for (uint64_t k = 0;; ++k) {
    const uint64_t t = static_cast<uint64_t>(std::llround(k * 1e9 / options.rate_hz));
    if (t > end) break;
    auto sample = history.At(t);
    if (!sample) continue;
    sample->sample_time_ns = t;
    sample->sequence = k + 1;
    server::ConvertModelSampleToXr(*sample, server::XrCalibration{});
    clip.samples.push_back(*sample);
  }
  return clip;
}

std::vector<ReplayClip> LoadReplayClips(const std::string& path, const ReplayOptions& options,
                                        double fps_override) {
  std::vector<SmplMotion> motions;
  if (std::filesystem::path(path).extension() == ".fpmc") {
    motions = LoadMotionCache(path);
  } else {
    MotionLoadOptions lo;
    lo.fps_override = fps_override;
    for (const auto& f : FindMotionFiles(path)) motions.push_back(LoadMotionFile(f, lo).motion);
  }
  std::vector<ReplayClip> clips;
  for (const auto& m : motions) {
    if (m.num_frames() < 2) continue;
    clips.push_back(MakeReplayClip(
        m.name, SynthesizeTrackers(m.world_local_rotations, m.root_positions), options));
  }
  return clips;
}

}  // namespace fisherposer::client
