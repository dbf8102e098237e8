#include "server/outputs/vmc_output.h"

#include <lo/lo.h>

#include <stdexcept>

namespace fisherposer::server {

const std::array<const char*, kBodyJoints> kVmcBoneNames = {
    "Hips",         "LeftUpperLeg",  "RightUpperLeg", "Spine",      "LeftLowerLeg", "RightLowerLeg",
    "Chest",        "LeftFoot",      "RightFoot",     "UpperChest", "LeftToes",     "RightToes",
    "Neck",         "LeftShoulder",  "RightShoulder", "Head",       "LeftUpperArm", "RightUpperArm",
    "LeftLowerArm", "RightLowerArm", "LeftHand",      "RightHand"};

namespace {
const Eigen::Matrix3f kFlipX = Eigen::Vector3f(-1, 1, 1).asDiagonal();
const Eigen::Matrix3f kFlipZ = Eigen::Vector3f(1, 1, -1).asDiagonal();

void AddTransform(lo_message m, const Eigen::Vector3f& p, const Eigen::Quaternionf& q) {
  for (float v : {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()}) lo_message_add_float(m, v);
}
}  // namespace

VmcTransform VmcRootFromXr(const Eigen::Vector3f& position, const Eigen::Quaternionf& rotation) {
  // R_unity = FlipZ * R_xr * FlipX: the body frame mirrored into Unity's, the world likewise.
  const Eigen::Matrix3f R = kFlipZ * rotation.toRotationMatrix() * kFlipX;
  return {kFlipZ * position, Eigen::Quaternionf(R).normalized()};
}

Eigen::Quaternionf VmcLocalFromSmpl(const Eigen::Quaternionf& local) {
  return Eigen::Quaternionf(local.w(), local.x(), -local.y(), -local.z());  // FlipX R FlipX
}

VmcOutput::VmcOutput(const std::string& target, const std::string& session, double max_rate_hz)
    : session_(session),
      min_interval_ns_(max_rate_hz > 0 ? static_cast<uint64_t>(1e9 / max_rate_hz) : 0) {
  const auto colon = target.rfind(':');
  if (colon == std::string::npos)
    throw std::invalid_argument("vmc.target must be host:port, got '" + target + "'");
  address_ = lo_address_new(target.substr(0, colon).c_str(), target.substr(colon + 1).c_str());
  if (!address_) throw std::invalid_argument("vmc.target: bad address '" + target + "'");
}

VmcOutput::~VmcOutput() { lo_address_free(static_cast<lo_address>(address_)); }

uint64_t VmcOutput::sent() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sent_;
}

void VmcOutput::Deliver(const SharedPoseResult& pose) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (session_.empty()) session_ = pose->session_id;  // drive one avatar: the first session seen
    if (pose->session_id != session_) return;
    if (last_sent_ns_ != 0 && pose->published_ns < last_sent_ns_ + min_interval_ns_) return;
    last_sent_ns_ = pose->published_ns;
    ++sent_;
  }
  lo_bundle bundle = lo_bundle_new(LO_TT_IMMEDIATE);
  const auto root = VmcRootFromXr(pose->root_translation, pose->local_rotations[0]);
  lo_message m = lo_message_new();
  lo_message_add_string(m, "root");
  AddTransform(m, root.position, root.rotation);
  lo_bundle_add_message(bundle, "/VMC/Ext/Root/Pos", m);
  for (int j = 1; j < kBodyJoints; ++j) {
    lo_message b = lo_message_new();
    lo_message_add_string(b, kVmcBoneNames[j]);
    AddTransform(b, Eigen::Vector3f::Zero(), VmcLocalFromSmpl(pose->local_rotations[j]));
    lo_bundle_add_message(bundle, "/VMC/Ext/Bone/Pos", b);
  }
  // Hips carries the identity locally (its world pose is the root's).
  lo_message hips = lo_message_new();
  lo_message_add_string(hips, kVmcBoneNames[0]);
  AddTransform(hips, Eigen::Vector3f::Zero(), Eigen::Quaternionf::Identity());
  lo_bundle_add_message(bundle, "/VMC/Ext/Bone/Pos", hips);
  lo_message ok = lo_message_new();
  lo_message_add_int32(ok, 1);
  lo_bundle_add_message(bundle, "/VMC/Ext/OK", ok);
  lo_message t = lo_message_new();
  lo_message_add_float(t, static_cast<float>(pose->sample_time_ns * 1e-9));
  lo_bundle_add_message(bundle, "/VMC/Ext/T", t);
  lo_send_bundle(static_cast<lo_address>(address_), bundle);
  lo_bundle_free_recursive(bundle);
}

}  // namespace fisherposer::server
