// Checks on one incoming tracker sample against the session's last accepted one. Every
// rejection has a reason the daemon counts (and reports as a gRPC status where there is a
// stream to report on); nothing here throws.
#pragma once

#include <optional>
#include <string_view>

#include "server/session/tracker_sample.h"

namespace fisherposer::server {

enum class RejectReason {
  kNotFinite,           // NaN or Inf anywhere
  kBadQuaternion,       // zero or far from unit length (|q| outside [0.9, 1.1])
  kPositionOutOfRange,  // beyond max_abs_position_m from the origin
  kTimeBackwards,       // sample time not after the last accepted one
  kTimeLeap,            // more than max_time_leap_ns after the last accepted one
  kDuplicateSequence,   // sequence number not after the last accepted one
};
std::string_view RejectReasonName(RejectReason r);

struct ValidationLimits {
  double max_abs_position_m = 100.0;
  uint64_t max_time_leap_ns = 10'000'000'000ull;  // 10 s
};

// `sample` may be modified: quaternions within tolerance are renormalised. `previous` is the
// last accepted sample of the session (none for its first).
std::optional<RejectReason> ValidateSample(TrackerSample& sample, const TrackerSample* previous,
                                           const ValidationLimits& limits = {});

}  // namespace fisherposer::server
