// VMC protocol output (OSC over UDP, through liblo), so avatar apps such as VSeeFace or
// Warudo can be driven by the daemon: each pose of the chosen session becomes one OSC bundle
// with /VMC/Ext/Root/Pos, a /VMC/Ext/Bone/Pos per humanoid bone, /VMC/Ext/OK and /VMC/Ext/T,
// rate limited. A PoseSink: Deliver sends one datagram and never blocks.
//
// Conventions: Unity is left-handed (+Y up, +Z forward). The world converts from OpenXR by
// flipping Z; body-local frames convert from SMPL's (body faces +Z, +X is the body's left) by
// flipping X (a Unity humanoid faces +Z with +X to its right). Local bone rotations are
// relative to the T-pose, as a normalized (VRM) humanoid expects.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

#include <Eigen/Geometry>

#include "server/publish/pose_hub.h"

namespace fisherposer::server {

// SMPL-22 joint -> Unity HumanBodyBones name.
extern const std::array<const char*, kBodyJoints> kVmcBoneNames;

struct VmcTransform {
  Eigen::Vector3f position;
  Eigen::Quaternionf rotation;
};
// Root (pelvis) pose in the OpenXR world -> Unity world.
VmcTransform VmcRootFromXr(const Eigen::Vector3f& position, const Eigen::Quaternionf& rotation);
// A local (child of its parent) SMPL rotation -> Unity local rotation.
Eigen::Quaternionf VmcLocalFromSmpl(const Eigen::Quaternionf& local);

class VmcOutput final : public PoseSink {
 public:
  // target "host:port"; session "" = the first session seen.
  VmcOutput(const std::string& target, const std::string& session, double max_rate_hz);
  ~VmcOutput() override;
  void Deliver(const SharedPoseResult& pose) override;
  uint64_t sent() const;

 private:
  void* address_ = nullptr;  // lo_address
  std::string session_;
  uint64_t min_interval_ns_;
  mutable std::mutex mu_;
  uint64_t last_sent_ns_ = 0, sent_ = 0;
};

}  // namespace fisherposer::server
