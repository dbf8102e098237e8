#include "server/session/sample_validation.h"

#include <cmath>

namespace fisherposer::server {

std::optional<DropReason> ValidateSample(TrackerSample& s, const TrackerSample* prev,
                                         const ValidationLimits& limits) {
  if (s.sample_time_ns > limits.max_sample_time_ns) return DropReason::kBadTime;
  for (auto& d : s.devices) {
    if (!d.tracked) continue;  // its pose means nothing (often all zeros): not_tracked later
    if (!d.position.allFinite() || !d.orientation.coeffs().allFinite())
      return DropReason::kNotFinite;
    const double n = d.orientation.norm();
    if (n < 0.9 || n > 1.1) return DropReason::kBadQuaternion;
    d.orientation.normalize();
    if (d.position.norm() > limits.max_abs_position_m) return DropReason::kPositionOutOfRange;
  }
  if (prev) {
    if (s.sequence <= prev->sequence) return DropReason::kDuplicateSequence;
    if (s.sample_time_ns <= prev->sample_time_ns) return DropReason::kTimeBackwards;
    if (s.sample_time_ns - prev->sample_time_ns > limits.max_time_leap_ns)
      return DropReason::kTimeLeap;
  }
  return std::nullopt;
}

}  // namespace fisherposer::server
