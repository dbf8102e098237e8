// Tracker frames for daemon tests: a procedural walk turned into the headset/grip signals a
// client sends.
#pragma once

#include <string>

#include "client/lib/replay_source.h"
#include "model/tracker_synthesis.h"
#include "server/edge/wire/proto_conversion.h"

namespace fisherposer::testing {

inline client::ReplayClip WalkClip(int frames, double phase = 0.0) {
  const auto walk = ProceduralWalk(frames, 60.0, phase);
  return client::MakeReplayClip(
      "walk", SynthesizeTrackers(walk.world_local_rotations, walk.root_positions), {});
}

inline v1::TrackerFrame Frame(const client::ReplayClip& clip, size_t k, const std::string& id,
                              uint64_t t0 = 1'000'000'000) {
  auto s = clip.samples[k];
  s.sample_time_ns += t0;
  v1::TrackerFrame f;
  server::ToProto(s, id, &f);
  return f;
}

}  // namespace fisherposer::testing
