// Core (protobuf-free) tracker sample of one session: client clock, and poses already in the
// model's world frame (SMPL: +Y up, metres; the network edge converts from OpenXR and scales
// by the user's height) with the head and hands at the head and wrist joints.
#pragma once

#include <array>
#include <cstdint>

#include <Eigen/Geometry>

namespace fisherposer::server {

enum TrackerDevice : int { kHeadDevice = 0, kLeftHandDevice = 1, kRightHandDevice = 2 };
inline constexpr int kNumDevices = 3;

struct DevicePose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  bool tracked = true;
};

struct TrackerSample {
  uint64_t sample_time_ns = 0;  // client clock
  uint64_t sequence = 0;
  std::array<DevicePose, kNumDevices> devices;
};

}  // namespace fisherposer::server
