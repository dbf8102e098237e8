// A motion on the SMPL-22 skeleton (canonical rest offsets, metres, +Y up): what training,
// evaluation and the replay adapter consume. Plus resampling and the preprocessed cache.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <torch/types.h>

namespace fisherposer {

struct SmplMotion {
  std::string name;  // source file (relative path) it came from
  double fps = 60.0;
  torch::Tensor world_local_rotations;  // [F,22,3,3] float32, joint 0 = global root orientation
  torch::Tensor root_positions;         // [F,3] float32, pelvis position in metres
  // Bit j: joint j's rotation came from a source joint. A joint the source's joint map leaves
  // out (Bandai's and the Daz rigs' spine2, the Daz rigs' feet) has a zero local rotation that
  // nobody measured: `eval` leaves it out of the rotation errors.
  uint32_t mapped_joints = kAllJointsMapped;
  static constexpr uint32_t kAllJointsMapped = (1u << 22) - 1;

  bool mapped(int joint) const { return (mapped_joints >> joint) & 1u; }
  int64_t num_frames() const { return root_positions.defined() ? root_positions.size(0) : 0; }
};

// Resamples to `fps` (slerp of local rotations, lerp of the root); integer ratios such as
// 120 -> 60 pick every 2nd frame exactly.
SmplMotion ResampleMotion(const SmplMotion& motion, double fps);
// Frames [begin, end).
SmplMotion SliceMotion(const SmplMotion& motion, int64_t begin, int64_t end);
// The motion lengthened to `frames` by holding its last pose; a motion at least that long is
// returned as is.
SmplMotion HoldToLength(const SmplMotion& motion, int64_t frames);

// The preprocessed cache: many clips in one file (LibTorch archive + a small header).
void SaveMotionCache(const std::string& path, const std::vector<SmplMotion>& clips);
std::vector<SmplMotion> LoadMotionCache(const std::string& path);  // throws std::runtime_error

}  // namespace fisherposer
