// Core (protobuf-free) tracker sample of one session, in the model's world frame
// conversion's input convention: OpenXR (+Y up, -Z forward, metres), client clock.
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
