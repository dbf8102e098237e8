// Checks on one incoming tracker sample against the session's last accepted one. Every
// rejection is a DropReason the daemon counts (and reports as a gRPC status where there is a
// stream to report on); nothing here throws.
#pragma once

#include <cstdint>
#include <optional>

#include "server/metrics/drop_reason.h"
#include "server/session/tracker_sample.h"

namespace fisherposer::server {

struct ValidationLimits {
  double max_abs_position_m = 100.0;
  uint64_t max_time_leap_ns = 10'000'000'000ull;  // 10 s
  // No clock a client has is near 2^62 ns (146 years); times beyond it are bad input, which
  // keeps every time computation downstream far from u64 wrap-around.
  uint64_t max_sample_time_ns = 1ull << 62;
};

// `sample` may be modified: quaternions within tolerance are renormalised. `previous` is the
// last accepted sample of the session (none for its first). Returns one of kNotFinite,
// kBadQuaternion, kPositionOutOfRange, kBadTime, kDuplicateSequence, kTimeBackwards, kTimeLeap.
std::optional<DropReason> ValidateSample(TrackerSample& sample, const TrackerSample* previous,
                                         const ValidationLimits& limits = {});

}  // namespace fisherposer::server
