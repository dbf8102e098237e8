#include "server/metrics/drop_reason.h"

#include <string>

#include "server/metrics/metrics_registry.h"

namespace fisherposer::server {

std::string_view DropReasonLabel(DropReason reason) {
  switch (reason) {
    case DropReason::kRateLimited:
      return "rate_limited";
    case DropReason::kNotFinite:
      return "not_finite";
    case DropReason::kBadQuaternion:
      return "bad_quaternion";
    case DropReason::kPositionOutOfRange:
      return "position_out_of_range";
    case DropReason::kBadTime:
      return "bad_time";
    case DropReason::kTimeBackwards:
      return "time_backwards";
    case DropReason::kTimeLeap:
      return "time_leap";
    case DropReason::kDuplicateSequence:
      return "duplicate_sequence";
    case DropReason::kNotTracked:
      return "not_tracked";
    case DropReason::kShuttingDown:
      return "shutting_down";
    case DropReason::kSessionEnded:
      return "session_ended";
    case DropReason::kOverload:
      return "overload";
    case DropReason::kStalled:
      return "stalled";
    case DropReason::kQueueFull:
      return "queue_full";
    case DropReason::kUdpTooShort:
      return "udp_too_short";
    case DropReason::kUdpTooLong:
      return "udp_too_long";
    case DropReason::kUdpBadMagic:
      return "udp_bad_magic";
    case DropReason::kUdpUnknownSession:
      return "udp_unknown_session";
    case DropReason::kUdpBadMac:
      return "udp_bad_mac";
    case DropReason::kUdpReplay:
      return "udp_replay";
    case DropReason::kUdpTooOld:
      return "udp_too_old";
    case DropReason::kUdpBadPayload:
      return "udp_bad_payload";
    case DropReason::kUdpHeaderMismatch:
      return "udp_header_mismatch";
    case DropReason::kCount:
      break;
  }
  return "unknown";
}

DropCounters::DropCounters(MetricsRegistry& metrics) {
  for (size_t r = 0; r < kDropReasonCount; ++r)
    counters_[r] = &metrics.GetCounter(
        "fisherposer_frames_dropped_total", "Frames or samples dropped, by reason",
        "reason=\"" + std::string(DropReasonLabel(static_cast<DropReason>(r))) + "\"");
}

void DropCounters::Count(DropReason reason, uint64_t n) {
  if (n > 0) counters_[static_cast<size_t>(reason)]->Inc(n);
}

uint64_t DropCounters::Value(DropReason reason) const {
  return counters_[static_cast<size_t>(reason)]->value();
}

}  // namespace fisherposer::server
