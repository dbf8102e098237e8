// How a source skeleton's joints correspond to SMPL-22, plus the source's up axis.
//
// File format (one entry per line, '#' starts a comment):
//   skeleton = my-rig          # a name for messages
//   up_axis  = y               # y (default) or z
//   lead_in_frames = 10        # frames at the start of every file that are not motion
//   pelvis   = Hips            # <SMPL joint name> = <source joint name>
//   left_hip = LeftUpLeg
//   ...
// SMPL joints left out are treated as rigid (zero local rotation). pelvis, head and both
// wrists are required; every mapped source joint must lie below the one mapped to its SMPL
// parent.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "model/skeleton.h"
#include "model/source_motion.h"

namespace fisherposer {

struct JointMap {
  std::string name;
  char up_axis = 'y';
  // Frames at the start of every file of this rig that are not captured motion, dropped on
  // loading: the CMU Daz conversions open with a T-pose frame and blend from it into the
  // capture over the next nine (a snap of tens of degrees in one frame).
  int lead_in_frames = 0;
  std::array<std::string, kNumJoints> source;  // empty = unmapped

  static JointMap Parse(const std::string& text, const std::string& origin);  // throws
  static JointMap Load(const std::string& path);
  std::string ToText() const;
};

// The built-in maps: bandai, cmu-asf, cmu-daz-bvh, cmu-cgspeed-bvh.
const std::vector<JointMap>& BuiltInJointMaps();
const JointMap& BuiltInJointMap(const std::string& name);  // throws std::invalid_argument
// The built-in map whose every source joint exists in `motion`; throws naming the skeleton
// joints if none fits.
const JointMap& DetectJointMap(const SourceMotion& motion);

}  // namespace fisherposer
