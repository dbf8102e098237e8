// The replay adapter's signal source: motion files (BVH, ASF/AMC, AMASS .npz) or motion caches
// -> SMPL motion -> head and hand trackers from forward kinematics (as the peers synthesize
// them) -> optional realism (noise, dropouts, body height) -> OpenXR HMD and grip poses
// (device offsets and axes) at the client's rate (72/90/120 Hz resampled from 60 fps).
#pragma once

#include <string>
#include <vector>

#include "model/tracker_synthesis.h"
#include "server/session/tracker_sample.h"

namespace fisherposer::client {

struct ReplayClip {
  std::string name;
  double rate_hz = 60;
  std::vector<server::TrackerSample> samples;  // OpenXR convention; sample times from 0
};

struct ReplayOptions {
  double rate_hz = 60.0;
  TrackerRealism realism;
};

// Trackers [T,3,3] / [T,3,3,3] in the model convention at 60 fps -> a clip.
ReplayClip MakeReplayClip(const std::string& name, const TrackerSignals& signals,
                          const ReplayOptions& options);
// Every motion file under `path` (or the file; `.fpmc` caches hold many clips).
std::vector<ReplayClip> LoadReplayClips(const std::string& path, const ReplayOptions& options,
                                        double fps_override = 0.0);

}  // namespace fisherposer::client
