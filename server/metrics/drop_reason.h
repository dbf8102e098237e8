// Every reason a tracker sample, a datagram or a model frame is dropped: one enum, its metric
// label (`fisherposer_frames_dropped_total{reason="..."}`) in one place, and the counters
// registered once per registry. docs/reliability.md lists them.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace fisherposer::server {

class Counter;
class MetricsRegistry;

enum class DropReason : uint8_t {
  // per-sample ingest (validation, rate limit, tracking state)
  kRateLimited,
  kNotFinite,           // NaN or Inf anywhere
  kBadQuaternion,       // zero or far from unit length
  kPositionOutOfRange,  // beyond sessions.max_position_m
  kBadTime,             // a sample time no clock produces (beyond 2^62 ns)
  kTimeBackwards,       // sample time not after the last accepted one
  kTimeLeap,            // more than sessions.max_time_leap_s after the last accepted one
  kDuplicateSequence,   // sequence number not after the last accepted one
  kNotTracked,          // a device reported lost tracking
  kShuttingDown,
  kSessionEnded,  // the session was closed or reaped (a stream still held its handle)
  // model frames
  kOverload,   // skipped: the session fell behind by more than max_pending_frames
  kStalled,    // pending frames discarded by a stalled pipeline
  kQueueFull,  // the batcher refused the session (backpressure)
  // UDP datagrams, before they reach a session
  kUdpTooShort,
  kUdpTooLong,
  kUdpBadMagic,
  kUdpUnknownSession,
  kUdpBadMac,
  kUdpReplay,
  kUdpTooOld,
  kUdpBadPayload,
  kUdpHeaderMismatch,
  kCount,
};
inline constexpr size_t kDropReasonCount = static_cast<size_t>(DropReason::kCount);

// The metric label, e.g. "time_leap", "udp_bad_mac".
std::string_view DropReasonLabel(DropReason reason);

// The labelled counters of one registry, looked up once.
class DropCounters {
 public:
  explicit DropCounters(MetricsRegistry& metrics);
  void Count(DropReason reason, uint64_t n = 1);
  uint64_t Value(DropReason reason) const;

 private:
  std::array<Counter*, kDropReasonCount> counters_{};
};

}  // namespace fisherposer::server
