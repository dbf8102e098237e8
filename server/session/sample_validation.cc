#include "server/session/sample_validation.h"

#include <cmath>

namespace fisherposer::server {

std::string_view RejectReasonName(RejectReason r) {
  switch (r) {
    case RejectReason::kNotFinite:
      return "not_finite";
    case RejectReason::kBadQuaternion:
      return "bad_quaternion";
    case RejectReason::kPositionOutOfRange:
      return "position_out_of_range";
    case RejectReason::kTimeBackwards:
      return "time_backwards";
    case RejectReason::kTimeLeap:
      return "time_leap";
    case RejectReason::kDuplicateSequence:
      return "duplicate_sequence";
  }
  return "unknown";
}

std::optional<RejectReason> ValidateSample(TrackerSample& s, const TrackerSample* prev,
                                           const ValidationLimits& limits) {
  for (auto& d : s.devices) {
    if (!d.position.allFinite() || !d.orientation.coeffs().allFinite())
      return RejectReason::kNotFinite;
    const double n = d.orientation.norm();
    if (n < 0.9 || n > 1.1) return RejectReason::kBadQuaternion;
    d.orientation.normalize();
    if (d.position.norm() > limits.max_abs_position_m) return RejectReason::kPositionOutOfRange;
  }
  if (prev) {
    if (s.sequence <= prev->sequence) return RejectReason::kDuplicateSequence;
    if (s.sample_time_ns <= prev->sample_time_ns) return RejectReason::kTimeBackwards;
    if (s.sample_time_ns - prev->sample_time_ns > limits.max_time_leap_ns)
      return RejectReason::kTimeLeap;
  }
  return std::nullopt;
}

}  // namespace fisherposer::server
