// Tracker signals from a body pose, as the peers synthesise them (reference §1): the head is
// joint 15 and the hands are joints 20/21, with global rotations from forward kinematics.
#pragma once

#include <torch/types.h>

namespace fisherposer {

struct TrackerSignals {
  torch::Tensor positions;  // [...,3,3]: head, left hand, right hand; xyz
  torch::Tensor rotations;  // [...,3,3,3]
};

// world_local_rotations [...,22,3,3] (joint 0 global), root_positions [...,3] (pelvis).
TrackerSignals SynthesizeTrackers(const torch::Tensor& world_local_rotations,
                                  const torch::Tensor& root_positions, double scale = 1.0);

// A procedural walk (turning slowly, arms swinging), for demos and tests that need motion
// without mocap files. [T,22,3,3] local rotations and [T,3] root positions at `fps`.
struct ProceduralMotion {
  torch::Tensor world_local_rotations;
  torch::Tensor root_positions;
};
ProceduralMotion ProceduralWalk(int64_t frames, double fps, double phase = 0.0);

}  // namespace fisherposer
